//! Fluid particle set (struct of arrays) and the SPH interaction sums of
//! eqs. (4), (5) and (7).

use super::eos::Tait;
use super::grid::{CellGrid, permute};
use super::kernel::CubicSpline;
use super::{Real, VecD};
use rayon::prelude::*;
use serde::Deserialize;

/// Parameters of the SPH fluid and its integrator. Deserialised from the
/// scene's `[solver]` and `[fluid]` sections.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SphParameters {
    /// Smoothing length over particle spacing, `h / Δx` (paper's `h`, half the
    /// support). Default 1.3.
    pub h_over_spacing: Real,
    /// Artificial viscosity `α` of eq. (7); the paper quotes 0.01-0.1. Default 0.1.
    pub alpha: Real,
    /// Artificial viscosity `β` of eq. (7); 0 in the paper. Default 0.
    pub beta: Real,
    /// Exponent `γ` of eq. (8). Default 7.
    pub gamma: Real,
    /// Courant number of the adaptive time step. Default 0.2.
    pub cfl: Real,
    /// Upper bound on the time step (s). Default 1e-3.
    pub dt_max: f64,
    /// Neighbour-grid cells per kernel support: 1 is the paper's grid of cell
    /// size `2h`, 2 halves the cells (fewer candidate pairs). Default 2.
    pub grid_reach: i32,
    /// Sound speed at rest (m/s); when absent, the rule under eq. (9):
    /// `c_s = 10·sqrt(2 g H)`.
    pub sound_speed: Option<Real>,
}

impl Default for SphParameters {
    fn default() -> Self {
        Self {
            h_over_spacing: 1.3,
            alpha: 0.1,
            beta: 0.0,
            gamma: 7.0,
            cfl: 0.2,
            dt_max: 1e-3,
            grid_reach: 2,
            sound_speed: None,
        }
    }
}

/// The fluid particles, struct of arrays, reordered by grid cell each step.
#[derive(Clone, Debug, Default)]
pub struct FluidParticles<const D: usize> {
    /// Positions `r_i` (m).
    pub positions: Vec<VecD<D>>,
    /// Velocities `v_i` (m/s).
    pub velocities: Vec<VecD<D>>,
    /// Densities `ρ_i` (kg/m³), evolved by the continuity equation (5).
    pub densities: Vec<Real>,
    /// Accelerations `dv_i/dt` of the last force evaluation (m/s²).
    pub accelerations: Vec<VecD<D>>,
    /// Density rates `dρ_i/dt` of the last force evaluation (kg/m³/s).
    pub density_rates: Vec<Real>,
    /// Permanent particle identifiers, carried through the reordering.
    pub ids: Vec<u32>,
    /// Mass of every fluid particle `m = ρ0 Δx^D` (kg).
    pub mass: Real,
}

impl<const D: usize> FluidParticles<D> {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Appends a particle at rest.
    pub fn push(&mut self, position: VecD<D>, density: Real) {
        self.ids.push(self.positions.len() as u32);
        self.positions.push(position);
        self.velocities.push(VecD::<D>::zeros());
        self.densities.push(density);
        self.accelerations.push(VecD::<D>::zeros());
        self.density_rates.push(0.0);
    }

    /// Reorders every per-particle array by `order` (from [`CellGrid::rebuild`]).
    pub fn reorder(&mut self, order: &[u32], scratch: &mut Scratch<D>) {
        permute(&mut self.positions, order, &mut scratch.vectors);
        permute(&mut self.velocities, order, &mut scratch.vectors);
        permute(&mut self.accelerations, order, &mut scratch.vectors);
        permute(&mut self.densities, order, &mut scratch.scalars);
        permute(&mut self.density_rates, order, &mut scratch.scalars);
        permute(&mut self.ids, order, &mut scratch.indices);
    }

    /// Total kinetic energy `Σ ½ m v²` (J, or J/m in 2D).
    pub fn kinetic_energy(&self) -> f64 {
        let m = self.mass as f64;
        self.velocities
            .par_iter()
            .map(|v| 0.5 * m * v.norm_squared() as f64)
            .sum()
    }

    /// Total linear momentum `Σ m v`.
    pub fn momentum(&self) -> VecD<D> {
        let m = self.mass;
        self.velocities
            .iter()
            .fold(VecD::<D>::zeros(), |acc, v| acc + v * m)
    }
}

/// Reusable buffers for reordering.
#[derive(Clone, Debug, Default)]
pub struct Scratch<const D: usize> {
    vectors: Vec<VecD<D>>,
    scalars: Vec<Real>,
    indices: Vec<u32>,
}

/// Per-particle state at the evaluation time used by the interaction sums:
/// the leapfrog's predicted density and velocity, and what eq. (8) derives
/// from the density.
#[derive(Clone, Debug, Default)]
pub struct Derived<const D: usize> {
    /// Density at the evaluation time (kg/m³).
    pub density: Vec<Real>,
    /// `p_i / ρ_i²` (m⁵/(kg·s²)).
    pub p_over_rho2: Vec<Real>,
    /// Local sound speed `c_i` (m/s).
    pub sound_speed: Vec<Real>,
    /// Velocity at the evaluation time (m/s).
    pub velocity: Vec<VecD<D>>,
}

/// Result of one evaluation of the interaction sums.
#[derive(Clone, Copy, Debug, Default)]
pub struct InteractionStats {
    /// `max_i h / (c_i + max_j |μ_ij|)`-relevant maximum of `c_i + max_j |μ_ij|` (m/s).
    pub max_signal_speed: Real,
}

/// Bits of a packed neighbour hit that hold the particle index; the rest
/// hold the neighbour range number.
const RANGE_SHIFT: u32 = 25;
const INDEX_MASK: u32 = (1 << RANGE_SHIFT) - 1;

/// Most fluid particles one world holds (the packed neighbour index limit).
pub const MAX_PARTICLES: usize = INDEX_MASK as usize;

/// Per-thread accumulation buffers of [`interact`].
#[derive(Clone, Debug, Default)]
pub struct PairScratch<const D: usize> {
    chunks: Vec<ChunkScratch<D>>,
}

#[derive(Clone, Debug, Default)]
struct ChunkScratch<const D: usize> {
    /// `(dv/dt, dρ/dt)` contributions of this chunk's pairs, per particle.
    sums: Vec<(VecD<D>, Real)>,
    /// Packed candidate hits of the current particle.
    hits: Vec<u32>,
}

/// Evaluates eqs. (4) and (5) for every fluid particle: writes
/// `dv_i/dt = −Σ_j m (p_i/ρ_i² + p_j/ρ_j² + Π_ij) ∇_i W_ij` (pressure and
/// artificial viscosity, eq. 7, without external forces) into
/// `accelerations` and `dρ_i/dt = Σ_j m v_ij · ∇_i W_ij` into
/// `density_rates`. `positions` and `derived` are in grid order.
///
/// Every pair is visited once (the grid's half stencil) and both particles
/// receive its terms, which are symmetric (`Π_ij = Π_ji`, `∇_j W = −∇_i W`),
/// so momentum is conserved to rounding. The particles are split into one
/// contiguous chunk per thread; each chunk accumulates into its own buffer
/// and the buffers are summed at the end (deterministic for a given thread
/// count).
#[allow(clippy::too_many_arguments)]
pub fn interact<const D: usize>(
    grid: &CellGrid<D>,
    kernel: &CubicSpline<D>,
    params: &SphParameters,
    mass: Real,
    positions: &[VecD<D>],
    derived: &Derived<D>,
    scratch: &mut PairScratch<D>,
    accelerations: &mut [VecD<D>],
    density_rates: &mut [Real],
) -> InteractionStats {
    let n = positions.len();
    let h = kernel.h();
    let support2 = kernel.support() * kernel.support();
    let eps = 0.001 * h * h;
    let (alpha, beta) = (params.alpha, params.beta);
    let spec = *grid.spec();
    let threads = rayon::current_num_threads().clamp(1, n.div_ceil(256).max(1));
    scratch.chunks.resize_with(threads, Default::default);
    let chunk_len = n.div_ceil(threads);
    let zero = (VecD::<D>::zeros(), 0.0);
    let max_signal = scratch
        .chunks
        .par_iter_mut()
        .enumerate()
        .map(|(chunk, ChunkScratch { sums, hits })| {
            sums.clear();
            sums.resize(n, zero);
            let mut signal: Real = 0.0;
            for i in chunk * chunk_len..((chunk + 1) * chunk_len).min(n) {
                let xi = positions[i];
                let vi = derived.velocity[i];
                let rho_i = derived.density[i];
                let pi = derived.p_over_rho2[i];
                let ci = derived.sound_speed[i];
                signal = signal.max(ci);
                // Phase 1: branch-free compaction of the candidates within
                // the support (most are outside it). Each hit packs the
                // neighbour index with its range's number (the periodic
                // shift). Range 0 holds the own cell: only `j > i` there.
                let ranges = grid.half_neighbour_ranges(spec.cell_coords(&xi));
                let mut count = 0usize;
                for (k, (range, shift)) in ranges.iter().enumerate() {
                    let start = if k == 0 {
                        range.start.max(i + 1)
                    } else {
                        range.start
                    };
                    let len = range.end.saturating_sub(start);
                    if hits.len() < count + len {
                        hits.resize(2 * (count + len), 0);
                    }
                    let tag = (k as u32) << RANGE_SHIFT;
                    let xs = xi - shift;
                    for (j, xj) in positions[start..range.end].iter().enumerate() {
                        let j = start + j;
                        let r = xs - xj;
                        hits[count] = j as u32 | tag;
                        count += usize::from(r.norm_squared() < support2);
                    }
                }
                let shifts = ranges.shifts();
                // Phase 2: the SPH terms of each pair, to both particles.
                let mut a = VecD::<D>::zeros();
                let mut dr = 0.0;
                for &packed in &hits[..count] {
                    let j = (packed & INDEX_MASK) as usize;
                    let r = xi - (positions[j] + shifts[(packed >> RANGE_SHIFT) as usize]);
                    let r2 = r.norm_squared();
                    let grad = r * kernel.grad_factor(r2.sqrt());
                    let vij = vi - derived.velocity[j];
                    let vr = vij.dot(&r);
                    let mut coeff = pi + derived.p_over_rho2[j];
                    if vr < 0.0 {
                        // Artificial viscosity, eq. (7).
                        let mu = h * vr / (r2 + eps);
                        let cj = derived.sound_speed[j];
                        let c_bar = 0.5 * (ci + cj);
                        let rho_bar = 0.5 * (rho_i + derived.density[j]);
                        coeff += (-alpha * c_bar * mu + beta * mu * mu) / rho_bar;
                        signal = signal.max(ci.max(cj) - mu);
                    }
                    let dv = grad * (mass * coeff);
                    let drho = mass * vij.dot(&grad);
                    a -= dv;
                    dr += drho;
                    let sj = &mut sums[j];
                    sj.0 += dv;
                    sj.1 += drho;
                }
                let si = &mut sums[i];
                si.0 += a;
                si.1 += dr;
            }
            signal
        })
        .reduce(|| 0.0, Real::max);
    let chunks = &scratch.chunks;
    accelerations
        .par_iter_mut()
        .zip(density_rates.par_iter_mut())
        .enumerate()
        .with_min_len(4096)
        .for_each(|(i, (acc, drho))| {
            let (mut a, mut d) = zero;
            for c in chunks {
                a += c.sums[i].0;
                d += c.sums[i].1;
            }
            *acc = a;
            *drho = d;
        });
    InteractionStats {
        max_signal_speed: max_signal,
    }
}

/// Fills `derived` with the state at the evaluation time `t_n + dt/2`
/// after the leapfrog's first half kick: `ρ* = ρ + dρ/dt·dt/2`,
/// `v* = v + a·dt/2` (the predicted end-of-step values, with `a` and `dρ/dt`
/// of the previous evaluation), then the pressure by the Tait equation (8)
/// and the local sound speed.
pub fn predict<const D: usize>(
    eos: &Tait,
    fluid: &FluidParticles<D>,
    half_dt: Real,
    derived: &mut Derived<D>,
) {
    let n = fluid.len();
    derived.density.resize(n, 0.0);
    derived.p_over_rho2.resize(n, 0.0);
    derived.sound_speed.resize(n, 0.0);
    derived.velocity.resize(n, VecD::<D>::zeros());
    derived
        .velocity
        .par_iter_mut()
        .zip(
            fluid
                .velocities
                .par_iter()
                .zip(fluid.accelerations.par_iter()),
        )
        .with_min_len(4096)
        .for_each(|(out, (v, a))| *out = v + a * half_dt);
    derived
        .density
        .par_iter_mut()
        .zip(derived.p_over_rho2.par_iter_mut())
        .zip(derived.sound_speed.par_iter_mut())
        .zip(
            fluid
                .densities
                .par_iter()
                .zip(fluid.density_rates.par_iter()),
        )
        .with_min_len(4096)
        .for_each(|(((rho_out, por2), c), (&rho, &drho))| {
            let rho = rho + drho * half_dt;
            *rho_out = rho;
            *por2 = eos.pressure(rho) / (rho * rho);
            *c = eos.sound_speed(rho);
        });
}
