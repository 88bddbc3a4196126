//! The cubic B-spline smoothing kernel of Monaghan and Lattanzio (1985),
//! eq. (6) of the paper.
//!
//! **h convention**: `h` is the paper's smoothing length, *half* the kernel
//! support. The kernel is non-zero for `r < 2h`; the neighbour grid's cell
//! size equals the support `2h`.

use super::{Real, VecD};

/// Cubic B-spline kernel `W(r, h)` in `D` dimensions (eq. 6), with the
/// normalisation `C = 2/(3h)` (1D), `10/(7πh²)` (2D), `1/(πh³)` (3D).
///
/// The paper prints the 2D constant as `10/(7h²)`; the π is required for the
/// kernel to integrate to one (Monaghan & Lattanzio 1985), which the tests
/// check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubicSpline<const D: usize> {
    h: Real,
    inv_h: Real,
    /// Normalisation constant `C` of eq. (6).
    c: Real,
}

impl<const D: usize> CubicSpline<D> {
    /// The kernel of smoothing length `h` (m), half the support.
    pub fn new(h: Real) -> Self {
        assert!(
            h > 0.0 && h.is_finite(),
            "smoothing length must be positive"
        );
        let pi = std::f32::consts::PI;
        let c = match D {
            1 => 2.0 / (3.0 * h),
            2 => 10.0 / (7.0 * pi * h * h),
            3 => 1.0 / (pi * h * h * h),
            _ => panic!("the cubic spline is defined for 1, 2 and 3 dimensions"),
        };
        Self {
            h,
            inv_h: 1.0 / h,
            c,
        }
    }

    /// Smoothing length `h` (m).
    pub fn h(&self) -> Real {
        self.h
    }

    /// Kernel support radius `2h` (m).
    pub fn support(&self) -> Real {
        2.0 * self.h
    }

    /// `W(r)` of eq. (6) for a distance `r ≥ 0` (m).
    #[inline]
    pub fn w(&self, r: Real) -> Real {
        let q = r * self.inv_h;
        if q < 1.0 {
            self.c * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            self.c * 0.25 * t * t * t
        } else {
            0.0
        }
    }

    /// `(dW/dr) / r`, so that the gradient of eq. (4) and (5) is
    /// `∇_i W_ij = r_ij · grad_factor(|r_ij|)`. Finite at `r = 0` (where the
    /// gradient itself vanishes) and zero at and beyond the support.
    #[inline]
    pub fn grad_factor(&self, r: Real) -> Real {
        let q = r * self.inv_h;
        if q < 1.0 {
            self.c * self.inv_h * self.inv_h * (-3.0 + 2.25 * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            -0.75 * self.c * self.inv_h * t * t / r
        } else {
            0.0
        }
    }

    /// `(W(r), grad_factor(r))` together and without branches, for inner
    /// loops over many pairs: with `t = max(2 − q, 0)` and `s = max(1 − q,
    /// 0)` the two pieces of eq. (6) are one expression,
    /// `W = C (t³/4 − s³)` and `dW/dr = (C/h)(3s² − 3t²/4)`.
    #[inline]
    pub fn w_and_grad_factor(&self, r: Real) -> (Real, Real) {
        let q = r * self.inv_h;
        let t = (2.0 - q).max(0.0);
        let s = (1.0 - q).max(0.0);
        let w = self.c * (0.25 * t * t * t - s * s * s);
        // (3s² − 0.75t²)/q = 2.25q − 3 exactly for q < 1; the guard only
        // keeps r = 0 (where the gradient vanishes) finite.
        let dw = self.c * self.inv_h * (3.0 * s * s - 0.75 * t * t);
        (w, dw / r.max(1e-12 * self.h))
    }

    /// `∇_i W(r_i − r_j)` for the separation `r_ij = r_i − r_j`.
    #[inline]
    pub fn gradient(&self, r_ij: &VecD<D>) -> VecD<D> {
        r_ij * self.grad_factor(r_ij.norm())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The branch-free pair evaluation equals the piecewise one.
    #[test]
    fn branch_free_pair_matches_the_pieces() {
        let k = CubicSpline::<3>::new(0.013);
        for i in 1..=300 {
            let r = i as Real * k.support() / 280.0;
            let (w, g) = k.w_and_grad_factor(r);
            let tol = 1e-4 * k.w(0.0);
            assert!((w - k.w(r)).abs() <= tol, "W at r = {r}");
            let tol_g = 1e-4 * k.grad_factor(1e-6).abs();
            assert!((g - k.grad_factor(r)).abs() <= tol_g, "grad at r = {r}");
        }
    }

    /// Midpoint-rule integral of `W` over a square/cube lattice of step `d`.
    fn lattice_integral<const D: usize>(kernel: &CubicSpline<D>, d: Real) -> f64 {
        let n = (kernel.support() / d).ceil() as i32 + 1;
        let mut sum = 0.0f64;
        let mut idx = [-n; D];
        loop {
            let mut r = VecD::<D>::zeros();
            for k in 0..D {
                r[k] = (idx[k] as Real + 0.5) * d;
            }
            sum += kernel.w(r.norm()) as f64 * (d as f64).powi(D as i32);
            let mut k = 0;
            loop {
                if k == D {
                    return sum;
                }
                idx[k] += 1;
                if idx[k] < n {
                    break;
                }
                idx[k] = -n;
                k += 1;
            }
        }
    }

    #[test]
    fn kernel_integrates_to_one_in_1d_2d_3d() {
        let h = 0.1;
        assert!((lattice_integral(&CubicSpline::<1>::new(h), h / 200.0) - 1.0).abs() < 1e-4);
        assert!((lattice_integral(&CubicSpline::<2>::new(h), h / 100.0) - 1.0).abs() < 1e-3);
        assert!((lattice_integral(&CubicSpline::<3>::new(h), h / 30.0) - 1.0).abs() < 2e-3);
    }

    #[test]
    fn gradient_is_antisymmetric_and_matches_finite_difference() {
        let k = CubicSpline::<3>::new(0.05);
        for &(x, y, z) in &[(0.01, 0.02, -0.03), (0.04, -0.03, 0.01), (0.001, 0.0, 0.0)] {
            let r = VecD::<3>::new(x, y, z);
            let g = k.gradient(&r);
            let g_back = k.gradient(&-r);
            assert!((g + g_back).norm() < 1e-6 * g.norm().max(1.0));
            // dW/dr by central differences along r.
            let d = 1e-5f64;
            let rn = r.norm() as f64;
            let dw = (k.w((rn + d) as Real) as f64 - k.w((rn - d) as Real) as f64) / (2.0 * d);
            let expected = dw / rn * r.map(f64::from);
            assert!((g.map(f64::from) - expected).norm() < 2e-2 * expected.norm().max(1.0));
        }
    }

    #[test]
    fn gradient_vanishes_at_and_beyond_support() {
        let k = CubicSpline::<2>::new(0.02);
        assert_eq!(k.gradient(&VecD::<2>::zeros()), VecD::<2>::zeros());
        for r in [0.04f32, 0.040001, 0.05, 1.0] {
            assert_eq!(k.grad_factor(r), 0.0);
            assert_eq!(k.w(r), 0.0);
        }
        // Continuous at q = 1 and q = 2.
        let below = k.grad_factor(0.02 * 0.99999) * 0.02;
        let above = k.grad_factor(0.02 * 1.00001) * 0.02;
        assert!((below - above).abs() < 1e-2 * below.abs());
        assert!(k.grad_factor(0.04 * 0.9999).abs() < 1e-3 * below.abs());
    }
}
