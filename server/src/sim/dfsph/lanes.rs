//! Pair sums in four lanes. A vector of up to three components padded to
//! four ([`Quad`]) is one 128-bit load, so a row's sum over its pairs
//! costs, per pair, one load of the neighbour's value, one of the pair's
//! gradient and one multiply-add: two pairs to a 256-bit register where
//! the CPU has AVX2 and FMA (detected at run time), lane by lane
//! otherwise. Against three scalar loads and multiply-adds per pair this
//! is what made the solver's pair loops faster on this project's x86-64
//! machine (the gathers of 8 lanes AVX2 offers were slower there than the
//! scalar loop).

use crate::sim::{Real, VecD};

/// Up to three components padded to four lanes (16-byte aligned). A
/// field gathered by [`dot`] has its unused lanes zero
/// ([`Quad::from_vec`]); a pair gradient of [`super::neighbours::PairList`]
/// holds `∇_i W_ij` in the first `D` lanes and `W_ij` in the last.
#[repr(C, align(16))]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Quad(pub [Real; 4]);

impl Quad {
    /// `v` in the first `D` lanes, the others zero.
    #[inline(always)]
    pub fn from_vec<const D: usize>(v: &VecD<D>) -> Self {
        Self::with_last(v, 0.0)
    }

    /// `v` in the first `D` lanes, `last` in the fourth, the others zero.
    #[inline(always)]
    pub fn with_last<const D: usize>(v: &VecD<D>, last: Real) -> Self {
        const { assert!(D <= 3, "a quad holds at most three components") };
        let mut q = [0.0; 4];
        q[..D].copy_from_slice(v.as_slice());
        q[3] = last;
        Self(q)
    }

    /// The first `D` lanes as a vector.
    #[inline(always)]
    pub fn vec<const D: usize>(&self) -> VecD<D> {
        VecD::<D>::from_fn(|k, _| self.0[k])
    }

    /// The fourth lane.
    #[inline(always)]
    pub fn last(&self) -> Real {
        self.0[3]
    }

    /// Sum of the four lanes' squares.
    #[inline(always)]
    pub fn norm_squared(&self) -> Real {
        let q = self.0.map(|x| x * x);
        (q[0] + q[2]) + (q[1] + q[3])
    }
}

impl std::ops::Add for Quad {
    type Output = Self;

    /// Lane by lane.
    #[inline(always)]
    fn add(self, other: Self) -> Self {
        Self(std::array::from_fn(|l| self.0[l] + other.0[l]))
    }
}

/// The sum of `pairs` and the sum of the squares of their first three
/// lanes: for pair gradients, `(Σ ∇W, Σ W)` and `Σ |∇W|²` (no gather, so
/// the compiler's own vector code serves every CPU).
#[inline(always)]
pub fn moments(pairs: &[Quad]) -> (Quad, Real) {
    let (sum, squares) = pairs
        .iter()
        .fold((Quad::default(), Quad::default()), |(sum, squares), q| {
            (sum + *q, squares + Quad(q.0.map(|x| x * x)))
        });
    (sum, squares.0[0] + squares.0[1] + squares.0[2])
}

/// Whether this CPU runs the AVX2 and FMA paths (detected once, then a
/// cached flag).
#[inline(always)]
fn wide() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `Σ_k field[index_k] · grad_k`, all four lanes (so a pair gradient's
/// `W_ij` lane meets the field's zero).
///
/// # Safety
/// `grad` is at least as long as `index`, and every index is below
/// `field.len()` (the AVX2 path loads without bounds checks).
#[inline(always)]
pub unsafe fn dot(index: &[u32], grad: &[Quad], field: &[Quad]) -> Real {
    #[cfg(target_arch = "x86_64")]
    if wide() {
        // SAFETY: the CPU has AVX2 and FMA; the rest is the caller's.
        return unsafe { avx2::dot(index, grad, field) };
    }
    dot_lanes(index, grad, field)
}

/// `Σ_k value(index_k) grad_k` lane by lane: the portable paths of
/// [`dot`] and [`scaled_sum`].
#[inline(always)]
fn lane_products(index: &[u32], grad: &[Quad], value: impl Fn(usize) -> Quad) -> Quad {
    let mut sum = [0.0; 4];
    for (&j, g) in index.iter().zip(grad) {
        let a = value(j as usize);
        for (sum, (a, g)) in sum.iter_mut().zip(a.0.iter().zip(&g.0)) {
            *sum += a * g;
        }
    }
    Quad(sum)
}

/// [`dot`] lane by lane (bounds checked).
fn dot_lanes(index: &[u32], grad: &[Quad], field: &[Quad]) -> Real {
    let sum = lane_products(index, grad, |j| field[j]).0;
    (sum[0] + sum[2]) + (sum[1] + sum[3])
}

/// `Σ_k scalar[index_k] grad_k` (for a pair gradient, the fourth lane is
/// `Σ_k s_k W_k`).
///
/// # Safety
/// As [`dot`], with `scalar` for `field`.
#[inline(always)]
pub unsafe fn scaled_sum(index: &[u32], grad: &[Quad], scalar: &[Real]) -> Quad {
    #[cfg(target_arch = "x86_64")]
    if wide() {
        // SAFETY: as in `dot`.
        return unsafe { avx2::scaled_sum(index, grad, scalar) };
    }
    scaled_sum_lanes(index, grad, scalar)
}

/// [`scaled_sum`] lane by lane (bounds checked).
fn scaled_sum_lanes(index: &[u32], grad: &[Quad], scalar: &[Real]) -> Quad {
    lane_products(index, grad, |j| Quad([scalar[j]; 4]))
}

/// The fields of Morris's laminar viscosity ([`super::viscosity`]) that
/// [`viscous_sum`] gathers, each with a value for every particle.
#[derive(Clone, Copy, Debug)]
pub struct ViscousFields<'a> {
    /// Positions in lanes (m).
    pub x: &'a [Quad],
    /// Velocities in lanes (m/s).
    pub v: &'a [Quad],
    /// Density ratios `ρ/ρ0`.
    pub rho: &'a [Real],
    /// The regulariser `0.01 h²` of `|r|²` (m²).
    pub eps: Real,
    /// `(L, 1/L)`: the period of each axis, zero along an axis that is not
    /// periodic (m, 1/m).
    pub wrap: (Quad, Quad),
}

/// `Σ_k grad_k (v_ik·r_ik) / ((|r_ik|² + eps) ρ_k)` of particle `i`, with
/// `r_ik` the nearest image of `x_i − x[index_k]` (`r − round(r/L) L`
/// along each periodic axis), `v_ik = v_i − v[index_k]` and `ρ_k =
/// rho[index_k]`: the sum of Morris's laminar viscosity.
///
/// # Safety
/// As [`dot`], for each of the fields.
#[inline(always)]
pub unsafe fn viscous_sum(index: &[u32], grad: &[Quad], f: &ViscousFields<'_>, i: usize) -> Quad {
    let (xi, vi) = (f.x[i], f.v[i]);
    #[cfg(target_arch = "x86_64")]
    if wide() {
        // SAFETY: as in `dot`.
        return unsafe { avx2::viscous_sum(index, grad, f, [xi, vi]) };
    }
    viscous_sum_lanes(index, grad, f, [xi, vi])
}

/// [`viscous_sum`] lane by lane (bounds checked), for a particle at `xi`
/// moving at `vi`.
fn viscous_sum_lanes(index: &[u32], grad: &[Quad], f: &ViscousFields, [xi, vi]: [Quad; 2]) -> Quad {
    let (x, v, rho, eps, wrap) = (f.x, f.v, f.rho, f.eps, f.wrap);
    let mut sum = [0.0; 4];
    for (&j, g) in index.iter().zip(grad) {
        let j = j as usize;
        let r: [Real; 4] = std::array::from_fn(|l| {
            let r = xi.0[l] - x[j].0[l];
            r - (r * wrap.1.0[l]).round() * wrap.0.0[l]
        });
        let vr: Real = (0..4).map(|l| (vi.0[l] - v[j].0[l]) * r[l]).sum();
        let r2: Real = r.iter().map(|r| r * r).sum();
        let s = vr / ((r2 + eps) * rho[j]);
        for (sum, g) in sum.iter_mut().zip(&g.0) {
            *sum += g * s;
        }
    }
    Quad(sum)
}

/// Pairs per chunk of [`kernel_pass`]: eight lanes of a 256-bit register.
const KERNEL_CHUNK: usize = 8;

/// Replaces the separation `r` in the first three lanes of each pair of
/// `pairs` by `g(|r|) r`, with `w(|r|)` in the fourth lane, where
/// `kernel(|r|) = (w, g)`: a kernel's value and gradient factor. Eight
/// pairs at a time in struct-of-arrays form, so that the kernel (its
/// square root and division included) runs in eight lanes with AVX2
/// (detected at run time).
pub fn kernel_pass(pairs: &mut [Quad], kernel: impl Fn(Real) -> (Real, Real) + Copy) {
    #[cfg(target_arch = "x86_64")]
    if wide() {
        // SAFETY: the CPU has AVX2 and FMA.
        return unsafe { avx2::kernel_pass(pairs, kernel) };
    }
    kernel_chunks(pairs, kernel);
}

/// [`kernel_pass`]'s body, compiled for the CPU of its caller.
#[inline(always)]
fn kernel_chunks(pairs: &mut [Quad], kernel: impl Fn(Real) -> (Real, Real) + Copy) {
    let mut chunks = pairs.chunks_exact_mut(KERNEL_CHUNK);
    for chunk in &mut chunks {
        let mut r = [0.0; KERNEL_CHUNK];
        for (r, q) in r.iter_mut().zip(chunk.iter()) {
            *r = q.norm_squared();
        }
        let mut w = [0.0; KERNEL_CHUNK];
        let mut g = [0.0; KERNEL_CHUNK];
        for l in 0..KERNEL_CHUNK {
            (w[l], g[l]) = kernel(r[l].sqrt());
        }
        for (l, q) in chunk.iter_mut().enumerate() {
            *q = Quad([q.0[0] * g[l], q.0[1] * g[l], q.0[2] * g[l], w[l]]);
        }
    }
    for q in chunks.into_remainder() {
        let (w, g) = kernel(q.norm_squared().sqrt());
        *q = Quad([q.0[0] * g, q.0[1] * g, q.0[2] * g, w]);
    }
}

/// The AVX2 and FMA paths: two pairs to a 256-bit register, two
/// registers in flight, an odd pair in 128 bits.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Quad, ViscousFields, kernel_chunks};
    use crate::sim::Real;
    use std::arch::x86_64::*;

    /// Horizontal sum of the four lanes.
    #[inline(always)]
    unsafe fn sum4(a: __m128) -> Real {
        unsafe {
            let h = _mm_add_ps(a, _mm_movehl_ps(a, a));
            _mm_cvtss_f32(_mm_add_ss(h, _mm_shuffle_ps::<1>(h, h)))
        }
    }

    /// The two 128-bit halves added.
    #[inline(always)]
    unsafe fn halves(a: __m256) -> __m128 {
        unsafe { _mm_add_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps::<1>(a)) }
    }

    /// `Σ_k a_k b_k` over `n` pairs, lane by lane, where `pair(k)` loads
    /// the factors of pairs `k` and `k + 1` into the halves of two 256-bit
    /// registers and `single(k)` those of pair `k` alone: two registers in
    /// flight, an odd pair in 128 bits.
    #[inline(always)]
    unsafe fn fused_sum(
        n: usize,
        pair: impl Fn(usize) -> (__m256, __m256),
        single: impl Fn(usize) -> (__m128, __m128),
    ) -> __m128 {
        unsafe {
            let (mut a, mut b) = (_mm256_setzero_ps(), _mm256_setzero_ps());
            let mut k = 0;
            while k + 4 <= n {
                let (x0, y0) = pair(k);
                let (x1, y1) = pair(k + 2);
                a = _mm256_fmadd_ps(x0, y0, a);
                b = _mm256_fmadd_ps(x1, y1, b);
                k += 4;
            }
            if k + 2 <= n {
                let (x0, y0) = pair(k);
                a = _mm256_fmadd_ps(x0, y0, a);
                k += 2;
            }
            let sum = halves(_mm256_add_ps(a, b));
            if k < n {
                let (x, y) = single(k);
                return _mm_fmadd_ps(x, y, sum);
            }
            sum
        }
    }

    /// `Σ_k field[index_k] · grad_k` (four lanes).
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `grad` is as long as `index`, and every
    /// index is below `field.len()`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn dot(index: &[u32], grad: &[Quad], field: &[Quad]) -> Real {
        unsafe {
            let f = |k: usize| {
                field
                    .get_unchecked(*index.get_unchecked(k) as usize)
                    .0
                    .as_ptr()
            };
            let g = |k: usize| grad.get_unchecked(k).0.as_ptr();
            // Two consecutive quads of `grad` are one 256-bit load.
            let pair = |k: usize| (_mm256_loadu2_m128(f(k + 1), f(k)), _mm256_loadu_ps(g(k)));
            let single = |k: usize| (_mm_load_ps(f(k)), _mm_load_ps(g(k)));
            sum4(fused_sum(index.len(), pair, single))
        }
    }

    /// `Σ_k scalar[index_k] grad_k`.
    ///
    /// # Safety
    /// As [`dot`], with `scalar` for `field`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn scaled_sum(index: &[u32], grad: &[Quad], scalar: &[Real]) -> Quad {
        unsafe {
            let s =
                |k: usize| _mm_broadcast_ss(scalar.get_unchecked(*index.get_unchecked(k) as usize));
            let g = |k: usize| grad.get_unchecked(k).0.as_ptr();
            let pair = |k: usize| (_mm256_set_m128(s(k + 1), s(k)), _mm256_loadu_ps(g(k)));
            let single = |k: usize| (s(k), _mm_load_ps(g(k)));
            let mut out = Quad::default();
            _mm_store_ps(out.0.as_mut_ptr(), fused_sum(index.len(), pair, single));
            out
        }
    }

    /// [`super::viscous_sum`], two pairs to a register; an odd pair with
    /// the upper half's gradient zero.
    ///
    /// # Safety
    /// As [`dot`], for each of the fields.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn viscous_sum(
        index: &[u32],
        grad: &[Quad],
        f: &ViscousFields,
        own: [Quad; 2],
    ) -> Quad {
        unsafe {
            let (x, v, rho, [xi, vi]) = (f.x, f.v, f.rho, own);
            let (eps, wrap) = (f.eps, f.wrap);
            let both = |q: &Quad| _mm256_broadcast_ps(&*(q.0.as_ptr() as *const __m128));
            let (xi, vi, eps) = (both(&xi), both(&vi), _mm256_set1_ps(eps));
            let (period, inv_period) = (both(&wrap.0), both(&wrap.1));
            let at = |field: &[Quad], j: u32| field.get_unchecked(j as usize).0.as_ptr();
            let rho_at = |j: u32| _mm_broadcast_ss(rho.get_unchecked(j as usize));
            // The contribution `g s` of pairs `j0` and `j1` of gradients `g`.
            let pair = |j0: u32, j1: u32, g: __m256| {
                let r = _mm256_sub_ps(xi, _mm256_loadu2_m128(at(x, j1), at(x, j0)));
                let periods = _mm256_round_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(
                    _mm256_mul_ps(r, inv_period),
                );
                let r = _mm256_fnmadd_ps(periods, period, r);
                let dv = _mm256_sub_ps(vi, _mm256_loadu2_m128(at(v, j1), at(v, j0)));
                // Per half: [v·r, r², v·r, r²], then each broadcast.
                let h = _mm256_hadd_ps(_mm256_mul_ps(r, dv), _mm256_mul_ps(r, r));
                let h = _mm256_hadd_ps(h, h);
                let vr = _mm256_permute_ps::<0b00_00_00_00>(h);
                let r2 = _mm256_permute_ps::<0b01_01_01_01>(h);
                let rho = _mm256_set_m128(rho_at(j1), rho_at(j0));
                let s = _mm256_div_ps(vr, _mm256_mul_ps(_mm256_add_ps(r2, eps), rho));
                _mm256_mul_ps(g, s)
            };
            let n = index.len();
            let (mut a, mut b) = (_mm256_setzero_ps(), _mm256_setzero_ps());
            let mut k = 0;
            while k + 2 <= n {
                let g = _mm256_loadu_ps(grad.get_unchecked(k).0.as_ptr());
                let c = pair(*index.get_unchecked(k), *index.get_unchecked(k + 1), g);
                (a, b) = (b, _mm256_add_ps(a, c));
                k += 2;
            }
            if k < n {
                let g = _mm256_zextps128_ps256(_mm_load_ps(grad.get_unchecked(k).0.as_ptr()));
                let j = *index.get_unchecked(k);
                a = _mm256_add_ps(a, pair(j, j, g));
            }
            let mut out = Quad::default();
            _mm_store_ps(out.0.as_mut_ptr(), halves(_mm256_add_ps(a, b)));
            out
        }
    }

    /// [`super::kernel_pass`] with AVX2 and FMA.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn kernel_pass(pairs: &mut [Quad], kernel: impl Fn(Real) -> (Real, Real) + Copy) {
        kernel_chunks(pairs, kernel);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::kernel::CubicSpline;

    /// Pseudo-random numbers in `[-1, 1)` (a linear congruential
    /// generator: the test needs no distribution, only variety).
    fn numbers(seed: u64) -> impl FnMut() -> Real {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 40) as Real / (1u64 << 23) as Real) - 1.0
        }
    }

    /// Rows of indices and gradients.
    type Rows = Vec<(Vec<u32>, Vec<Quad>)>;

    /// A field of `n` values, rows of every length from 0 to 40 into it.
    fn case(n: usize) -> (Vec<Quad>, Vec<Real>, Rows) {
        let mut x = numbers(7);
        let field = (0..n)
            .map(|_| Quad::from_vec(&VecD::<3>::from_fn(|_, _| x())))
            .collect();
        let scalar = (0..n).map(|_| x()).collect();
        let rows = (0..=40)
            .map(|len| {
                let index = (0..len)
                    .map(|_| ((x() + 1.0) * 0.5 * n as Real) as u32)
                    .collect();
                let grad = (0..len).map(|_| Quad([x(), x(), x(), x()])).collect();
                (index, grad)
            })
            .collect();
        (field, scalar, rows)
    }

    #[test]
    fn the_sums_of_both_paths_are_those_of_the_plain_loop() {
        let (field, scalar, rows) = case(97);
        for (index, grad) in &rows {
            let plain_dot: Real = index
                .iter()
                .zip(grad)
                .map(|(&j, g)| {
                    (0..4)
                        .map(|l| field[j as usize].0[l] * g.0[l])
                        .sum::<Real>()
                })
                .sum();
            let plain_sum: [Real; 4] = std::array::from_fn(|l| {
                index
                    .iter()
                    .zip(grad)
                    .map(|(&j, g)| scalar[j as usize] * g.0[l])
                    .sum()
            });
            // SAFETY: the rows' indices are below the fields' length.
            let dispatched =
                unsafe { (dot(index, grad, &field), scaled_sum(index, grad, &scalar)) };
            for (d, s) in [
                dispatched,
                (
                    dot_lanes(index, grad, &field),
                    scaled_sum_lanes(index, grad, &scalar),
                ),
            ] {
                assert!(
                    (d - plain_dot).abs() <= 1e-5 * (1.0 + plain_dot.abs()),
                    "{} pairs: {d} against {plain_dot}",
                    index.len()
                );
                for (l, (got, want)) in s.0.iter().zip(&plain_sum).enumerate() {
                    assert!(
                        (got - want).abs() <= 1e-5 * (1.0 + want.abs()),
                        "{} pairs, lane {l}",
                        index.len()
                    );
                }
            }
        }
    }

    #[test]
    fn the_moments_are_the_sums_of_the_pairs_and_of_their_squares() {
        let (_, _, rows) = case(10);
        for (_, grad) in &rows {
            let (sum, squares) = moments(grad);
            for l in 0..4 {
                let plain: Real = grad.iter().map(|q| q.0[l]).sum();
                assert!((sum.0[l] - plain).abs() <= 1e-5 * (1.0 + plain.abs()));
            }
            let plain: Real = grad.iter().map(|q| q.vec::<3>().norm_squared()).sum();
            assert!((squares - plain).abs() <= 1e-5 * (1.0 + plain));
        }
    }

    #[test]
    fn the_viscous_sums_of_both_paths_are_those_of_the_plain_loop() {
        let (x, rho, rows) = case(61);
        let (v, _, _) = case(61);
        let rho: Vec<Real> = rho.iter().map(|r| 1.0 + 0.1 * r).collect();
        // The sums of particle 3 (its own pair, where rows have it, adds 0).
        let (i, eps) = (3, 0.01);
        let (xi, vi) = (x[i], v[i]);
        // No periodic axis, and a period of 0.7 along the second.
        for period in [0.0, 0.7] {
            let l = Quad([0.0, period, 0.0, 0.0]);
            let wrap = (l, Quad(l.0.map(|l| if l > 0.0 { 1.0 / l } else { 0.0 })));
            for (index, grad) in &rows {
                let mut plain = VecD::<3>::zeros();
                for (&j, g) in index.iter().zip(grad) {
                    let j = j as usize;
                    let mut r = xi.vec::<3>() - x[j].vec::<3>();
                    if period > 0.0 {
                        r[1] -= (r[1] / period).round() * period;
                    }
                    let vr = (vi.vec::<3>() - v[j].vec::<3>()).dot(&r);
                    plain += g.vec::<3>() * (vr / ((r.norm_squared() + eps) * rho[j]));
                }
                let fields = ViscousFields {
                    x: &x,
                    v: &v,
                    rho: &rho,
                    eps,
                    wrap,
                };
                // SAFETY: the rows' indices are below the fields' length.
                let dispatched = unsafe { viscous_sum(index, grad, &fields, i) };
                let lanes = viscous_sum_lanes(index, grad, &fields, [xi, vi]);
                for sum in [dispatched, lanes] {
                    let error = (sum.vec::<3>() - plain).norm();
                    assert!(
                        error <= 1e-4 * (1.0 + plain.norm()),
                        "{} pairs",
                        index.len()
                    );
                }
            }
        }
    }

    #[test]
    fn the_kernel_pass_gives_each_pair_its_kernel_value_and_gradient() {
        let kernel = CubicSpline::<3>::new(0.01);
        let mut x = numbers(11);
        // 8 chunks and a remainder, at separations across the support.
        let r: Vec<VecD<3>> = (0..67)
            .map(|_| VecD::<3>::from_fn(|_, _| 0.02 * x()))
            .collect();
        let unpassed: Vec<Quad> = r.iter().map(Quad::from_vec).collect();
        let (mut dispatched, mut lanes) = (unpassed.clone(), unpassed);
        kernel_pass(&mut dispatched, |d| kernel.w_and_grad_factor(d));
        kernel_chunks(&mut lanes, |d| kernel.w_and_grad_factor(d));
        let (w_scale, g_scale) = (kernel.w(0.0), kernel.grad_factor(kernel.h()) * kernel.h());
        for pairs in [&dispatched, &lanes] {
            for (r, q) in r.iter().zip(pairs) {
                let (w, grad) = (kernel.w(r.norm()), kernel.gradient(r));
                assert!(
                    (q.last() - w).abs() <= 1e-5 * w_scale,
                    "{r:?}: {} against {w}",
                    q.last()
                );
                assert!(
                    (q.vec::<3>() - grad).norm() <= 1e-5 * g_scale.abs(),
                    "{r:?}"
                );
            }
        }
        let pairs = dispatched;
        assert!(pairs.iter().any(|q| q.last() == 0.0) && pairs.iter().any(|q| q.last() > 0.0));
    }
}
