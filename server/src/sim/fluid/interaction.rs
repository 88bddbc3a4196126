//! The SPH sums of the WCSPH method: the state at the evaluation time
//! (density, eq. 8 pressure and sound speed, velocity) and one neighbour
//! pass for the accelerations of eqs. (4), (7) and the density rate of
//! eq. (5).

use super::particles::FluidParticles;
use super::wcsph::SphParameters;
use crate::sim::eos::Tait;
use crate::sim::grid::CellGrid;
use crate::sim::kernel::CubicSpline;
use crate::sim::{Real, VecD};
use rayon::prelude::*;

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

/// What one evaluation of the interaction sums found for the time step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InteractionStats {
    /// Largest local sound speed `max_i c_i` (m/s), eq. (8).
    pub max_sound_speed: Real,
    /// Largest `|μ_ij| = h |v_ij·r_ij| / (r_ij² + 0.001h²)` of eq. (7) over
    /// approaching pairs (`v_ij·r_ij < 0`), zero when none approach (m/s).
    pub max_approach_speed: Real,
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
    let (max_sound, max_approach) = scratch
        .chunks
        .par_iter_mut()
        .enumerate()
        .map(|(chunk, ChunkScratch { sums, hits })| {
            sums.clear();
            sums.resize(n, zero);
            let (mut sound, mut approach): (Real, Real) = (0.0, 0.0);
            for i in chunk * chunk_len..((chunk + 1) * chunk_len).min(n) {
                let xi = positions[i];
                let vi = derived.velocity[i];
                let rho_i = derived.density[i];
                let pi = derived.p_over_rho2[i];
                let ci = derived.sound_speed[i];
                sound = sound.max(ci);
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
                        approach = approach.max(-mu);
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
            (sound, approach)
        })
        .reduce(|| (0.0, 0.0), |(c1, m1), (c2, m2)| (c1.max(c2), m1.max(m2)));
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
        max_sound_speed: max_sound,
        max_approach_speed: max_approach,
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
