//! The SPH operators of DFSPH and the relaxed Jacobi solve shared by its
//! constant-density and divergence-free solvers (Bender & Koschier 2017,
//! Alg. 2 and 3), in SPlisHSPlasH's scaling: densities as ratios
//! `ρ̂ = ρ/ρ0`, fluid volume `V = m/ρ0`, boundary volumes `V_k` (Akinci),
//! and the pressure unknown `β_i = ρ0 p_i/ρ_i²` (m²/s², Bender & Koschier's
//! `κ_i/ρ_i` divided by the step's `dt²` or `dt`).

use super::lanes::Quad;
use super::neighbours::{MIN_CHUNK, Neighbours, PairList};
use crate::sim::{Real, VecD};
use rayon::prelude::*;

/// Sums of `|∇ρ̂|²` below which a particle (alone, or at a free surface
/// with almost no neighbours) gets no pressure (1/m²).
const FACTOR_EPS: Real = 1e-5;

/// Weight of the fluid particle's own pressure in its boundary terms: 1 as
/// SPlisHSPlasH, consistent with the factor (whose boundary term carries
/// `β_i` once); Akinci's mirror `β_k = β_i` would be 2.
const BOUNDARY_PRESSURE: Real = 1.0;

/// Summed density ratio `ρ̂_i = V (W(0) + Σ_j W_ij) + Σ_k V_k W_ik`, the
/// DFSPH factor (Bender & Koschier 2017, eq. 11, divided by `ρ_i`)
/// `1 / (|Σ_j V ∇W_ij + Σ_k V_k ∇W_ik|² + Σ_j |V ∇W_ij|²)`, the fluid
/// gradient `Σ_j ∇W_ij` and the boundary gradient `Σ_k V_k ∇W_ik` of
/// every particle of `lists`, with
/// fluid volume `volume` (m^D), the Akinci volumes of the static
/// boundary and of the moving solids (`boundary_volumes`, `solid_volumes`)
/// and the kernel's `w0 = W(0)`. The sums over `k` run over both.
#[allow(clippy::too_many_arguments)]
pub(super) fn density_and_factor<const D: usize>(
    lists: &Neighbours<D>,
    volume: Real,
    boundary_volumes: &[Real],
    solid_volumes: &[Real],
    w0: Real,
    rho_hat: &mut [Real],
    factor: &mut [Real],
    fluid_grad: &mut [VecD<D>],
    boundary_grad: &mut [VecD<D>],
) {
    let v = volume;
    let boundaries = [
        (&lists.boundary, boundary_volumes),
        (&lists.solid, solid_volumes),
    ];
    rho_hat
        .par_iter_mut()
        .zip(factor.par_iter_mut())
        .zip(fluid_grad.par_iter_mut())
        .zip(boundary_grad.par_iter_mut())
        .enumerate()
        .with_min_len(MIN_CHUNK)
        .for_each(|(i, (((rho, alpha), grad_f), grad_b))| {
            // `(Σ_j ∇W_ij, Σ_j W_ij)` and `Σ_j |∇W_ij|²`; `(Σ_k V_k ∇W_ik,
            // Σ_k V_k W_ik)`.
            let (fluid, sum_sq) = lists.fluid.of(i).moments();
            let boundary = boundaries
                .iter()
                .map(|(list, volumes)| list.of(i).scaled_sum(volumes))
                .fold(Quad::default(), |a, b| a + b);
            let (grad, gb) = (fluid.vec::<D>(), boundary.vec::<D>());
            *rho = v * (w0 + fluid.last()) + boundary.last();
            *grad_f = grad;
            *grad_b = gb;
            let denom = (grad * v + gb).norm_squared() + v * v * sum_sq;
            *alpha = if denom > FACTOR_EPS { 1.0 / denom } else { 0.0 };
        });
}

/// The operators of one configuration: its neighbour lists and volumes.
pub(super) struct Operators<'a, const D: usize> {
    /// Neighbour lists of the configuration.
    pub lists: &'a Neighbours<D>,
    /// Fluid particle volume `V = m/ρ0` (m^D).
    pub volume: Real,
    /// `Σ_j ∇W_ij` of every fluid particle (1/m^(D+1)), from
    /// [`density_and_factor`]: the particle's own term of every fluid sum
    /// below, taken out of the pair loops (`Σ_j (u_i − u_j)·∇W_ij =
    /// u_i·Σ_j ∇W_ij − Σ_j u_j·∇W_ij`), which then do three operations
    /// fewer per pair.
    pub fluid_grad: &'a [VecD<D>],
    /// `Σ_k V_k ∇W_ik` of every fluid particle (1/m) over the static
    /// boundary and the moving solids, from [`density_and_factor`]: the
    /// boundary does not accelerate within a step, so every boundary term
    /// of the solve's matrix is this sum times a particle's own quantity.
    pub boundary_grad: &'a [VecD<D>],
}

impl<const D: usize> Operators<'_, D> {
    /// Rate of the density ratio under the velocity field `u` with the
    /// boundary at rest (the moving solids' own velocity is the caller's,
    /// [`super::Dfsph`]'s source terms):
    /// `Σ_j V (u_i − u_j)·∇W_ij + Σ_k V_k u_i·∇W_ik` (1/s), as
    /// `u_i·(V Σ_j ∇W_ij + Σ_k V_k ∇W_ik) − V Σ_j u_j·∇W_ij`, with `u`
    /// in lanes ([`Quad::from_vec`]).
    #[inline(always)]
    pub fn density_rate(&self, u: &[Quad], i: usize) -> Real {
        let others = self.lists.fluid.of(i).dot(u);
        let own = self.fluid_grad[i] * self.volume + self.boundary_grad[i];
        u[i].vec::<D>().dot(&own) - self.volume * others
    }

    /// Pressure acceleration of eq. (4)'s symmetric form,
    /// `a_i = −Σ_j V (β_i + β_j) ∇W_ij − c Σ_k V_k β_i ∇W_ik` with
    /// `c` = [`BOUNDARY_PRESSURE`], as
    /// `−β_i (V Σ_j ∇W_ij + c Σ_k V_k ∇W_ik) − V Σ_j β_j ∇W_ij`, in lanes
    /// ([`Quad::from_vec`]).
    pub fn pressure_acceleration(&self, beta: &[Real], out: &mut [Quad]) {
        out.par_iter_mut()
            .enumerate()
            .with_min_len(MIN_CHUNK)
            .for_each(|(i, a)| {
                let others = self.lists.fluid.of(i).scaled_sum(beta).vec::<D>();
                let own =
                    self.fluid_grad[i] * self.volume + self.boundary_grad[i] * BOUNDARY_PRESSURE;
                *a = Quad::from_vec(&-(own * beta[i] + others * self.volume));
            });
    }

    /// Adds to `forces[owner(k)]` the force (N, or N/m in 2D) that the
    /// pressure `beta` exerts on the boundary particles `k` of `list` (of
    /// Akinci volumes `volumes`): the reaction `m c β_i V_k ∇W_ik` of each
    /// boundary term of [`Self::pressure_acceleration`]. Tasks of
    /// [`MIN_CHUNK`] particles sum into their own row of `partial`
    /// (scratch, one row of `forces.len()` per task), added up after.
    #[allow(clippy::too_many_arguments)]
    pub fn add_boundary_forces(
        &self,
        list: &PairList<D>,
        volumes: &[Real],
        owner: impl Fn(usize) -> usize + Sync,
        beta: &[Real],
        mass: Real,
        forces: &mut [VecD<D>],
        partial: &mut Vec<VecD<D>>,
    ) {
        let owners = forces.len();
        if owners == 0 {
            return;
        }
        let n = beta.len();
        partial.clear();
        partial.resize(n.div_ceil(MIN_CHUNK) * owners, VecD::<D>::zeros());
        partial
            .par_chunks_mut(owners)
            .enumerate()
            .for_each(|(task, sums)| {
                let lo = task * MIN_CHUNK;
                for (i, &bi) in beta.iter().enumerate().take(n.min(lo + MIN_CHUNK)).skip(lo) {
                    if bi == 0.0 {
                        continue;
                    }
                    for (k, _, gik) in list.of(i).pairs::<D>() {
                        sums[owner(k)] += gik * (BOUNDARY_PRESSURE * mass * bi * volumes[k]);
                    }
                }
            });
        for sums in partial.chunks(owners) {
            forces.iter_mut().zip(sums).for_each(|(f, s)| *f += s);
        }
    }
}

/// Settings of one relaxed Jacobi solve.
pub(super) struct Settings {
    /// Time factor of the density change a pressure causes: `dt²` for the
    /// constant-density solve (density ratio), `dt` for the divergence-free
    /// solve (its rate).
    pub scale: Real,
    /// Jacobi relaxation `ω` ([`super::DfsphParameters::relaxation`]).
    pub relaxation: Real,
    /// Projected update (pressures may fall, never below zero) instead of
    /// compression-only ([`super::WarmStart`]).
    pub projected: bool,
    /// Mean error at which the solve stops (units of the source).
    pub tolerance: Real,
    /// Iterations done at least.
    pub min_iterations: u32,
    /// Iterations done at most.
    pub max_iterations: u32,
    /// Particles with fewer fluid and boundary neighbours take no part
    /// (their estimate is unreliable at a free surface); 0 for all.
    pub min_neighbours: usize,
}

/// Result of one solve.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Outcome {
    /// Iterations done.
    pub iterations: u32,
    /// Mean remaining error (units of the source) of the last iteration.
    pub error: Real,
}

/// Solves `scale · density_rate(a(β))_i = s_i` for the compressed
/// particles by relaxed Jacobi (Bender & Koschier 2017, Alg. 2 and 3):
/// `β_i ← β_i − ω min(s_i − scale·(Aβ)_i, 0) · factor_i / scale`. Only
/// compression is corrected (the residual is clamped at zero), so a free
/// surface does not pull. `beta` holds the warm start on entry and the
/// solution on exit; `accel` the pressure acceleration of the solution.
pub(super) fn solve<const D: usize>(
    ops: &Operators<'_, D>,
    source: &[Real],
    factor: &[Real],
    beta: &mut [Real],
    accel: &mut [Quad],
    settings: &Settings,
) -> Outcome {
    let n = beta.len();
    let mut out = Outcome::default();
    if n == 0 {
        return out;
    }
    let inv_scale = settings.relaxation / settings.scale;
    loop {
        ops.pressure_acceleration(beta, accel);
        let accel = &*accel;
        let sum: f64 = beta
            .par_iter_mut()
            .enumerate()
            .with_min_len(MIN_CHUNK)
            .map(|(i, b)| {
                if ops.lists.count(i) < settings.min_neighbours {
                    return 0.0;
                }
                let a_beta = settings.scale * ops.density_rate(accel, i);
                let residual = source[i] - a_beta;
                if settings.projected {
                    *b = (*b - residual * factor[i] * inv_scale).max(0.0);
                } else {
                    *b -= residual.min(0.0) * factor[i] * inv_scale;
                }
                (-residual).max(0.0) as f64
            })
            .sum();
        out.iterations += 1;
        out.error = (sum / n as f64) as Real;
        let converged =
            out.iterations >= settings.min_iterations && out.error <= settings.tolerance;
        if converged || out.iterations >= settings.max_iterations {
            break;
        }
    }
    ops.pressure_acceleration(beta, accel);
    out
}
