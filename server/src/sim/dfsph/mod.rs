//! Divergence-free SPH (DFSPH): an implicit pressure solver beside the
//! paper's weakly compressible one. Bender & Koschier, "Divergence-free
//! smoothed particle hydrodynamics" (SCA 2015) and "Divergence-free SPH for
//! incompressible and highly viscous fluids" (TVCG 2017); the reference
//! implementation is SPlisHSPlasH's `TimeStepDFSPH`.
//!
//! **Density** by summation with the boundary particles' Akinci et al.
//! (2012) volumes ([`boundary`]): the static walls' and those of rigid
//! solids moving through the fluid (the haptic probes), whose velocity
//! enters both solves' sources and whose share of the pressure is the
//! fluid's force on them. **Step** (Bender & Koschier 2017, Alg. 1):
//!
//! 1. non-pressure accelerations at the current state: the laminar
//!    viscosity ([`viscosity`]) and the caller's [`ExternalForces`];
//! 2. `v* = v + dt a`;
//! 3. constant-density solve: pressures that bring the predicted density
//!    `ρ̂ + dt ∇·(ρ̂ v*)` back to `ρ0` where it compresses, `v += dt a_p`;
//! 4. drift `x += dt v`;
//! 5. neighbour lists at the new positions ([`neighbours`]): the grid
//!    rebuilt, the particles reordered and the candidates searched again
//!    only once a particle has moved half the skin
//!    ([`DfsphParameters::neighbour_skin`]) since the last search, or,
//!    while searching those alone has cost less than a full search
//!    ([`PATCH_COST`]), only their rows;
//! 6. densities and DFSPH factors at the new positions;
//! 7. divergence-free solve: pressures that cancel the compressive
//!    density rate, `v += dt a_v`.
//!
//! Both solves are warm-started with half the previous step's pressure
//! (stored `dt`-independent, SPlisHSPlasH's choice) and iterate at least
//! [`DfsphParameters::min_density_iterations`] and
//! [`DfsphParameters::min_divergence_iterations`] times, until the mean
//! error is below the tolerance; [`WarmStart`] says how a solve starts
//! and whether a pressure may fall within it.

pub mod boundary;
pub mod lanes;
mod method;
pub use method::{BOUNDARY_GAP, BOUNDARY_LAYERS, BOUNDARY_MAX_H_OVER_SPACING};
pub mod neighbours;
mod solve;
pub mod viscosity;

#[cfg(test)]
mod tests;

use self::boundary::{MovingBoundary, StaticBoundary};
use self::lanes::Quad;
use self::neighbours::{MIN_CHUNK, Movers, Neighbours};
use self::solve::{Operators, Settings, density_and_factor, solve};
use super::fluid::{FluidParticles, Scratch, SolidPose};
use super::grid::{CellGrid, GridSpec, permute};
use super::kernel::CubicSpline;
use super::{Real, VecD};
use rayon::prelude::*;
use serde::Deserialize;

pub use crate::sim::fluid::ExternalForces;

/// How each solve starts from the previous step's pressure and moves it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarmStart {
    /// SPlisHSPlasH's: half the previous pressure where the particle is
    /// compressed, and within a solve pressures only rise (the residual
    /// is clamped to compression). The default, stable in every test.
    #[default]
    Half,
    /// The whole previous pressure, with a projected Jacobi update
    /// (IISPH's clamp `β ≥ 0`, Ihmsen et al. 2014) so that a pressure left
    /// too high can fall. A fluid near rest then needs only the minimum
    /// iterations (measured on `haptic_default`: 2.3 density iterations
    /// per step against 10-20 with `half`, which is what holds that scene
    /// in real time), but in the 20 cm resting tanks of the tests at
    /// `h = 1.3Δx` particles went through the floor within 1 s, and
    /// `haptic_default` filled 10 cm deep instead of 8 erupts at rest
    /// within 0.5 s (particles thrown 14 cm above the surface): use it for
    /// shallow, haptic-speed scenes and check with `simulate` first.
    Full,
}

impl WarmStart {
    /// The start of a solve from the previous step's pressure `last`, for a
    /// particle that is (`loaded`) or is not compressed at the start.
    #[inline]
    fn start(self, last: Real, loaded: bool) -> Real {
        match self {
            Self::Half if loaded => 0.5 * last,
            Self::Half => 0.0,
            Self::Full => last,
        }
    }
}

/// Parameters of the DFSPH solver.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DfsphParameters {
    /// Courant number of `dt = cfl · 0.4 · Δx / v_max` (SPlisHSPlasH's rule,
    /// `Δx` the particle spacing). Default 0.5.
    pub cfl: Real,
    /// Largest time step (s); also the step of a fluid at rest. Default 5e-3.
    pub dt_max: f64,
    /// Smallest time step (s). Default 1e-5.
    pub dt_min: f64,
    /// Mean density error at which the constant-density solve stops, as a
    /// fraction of `ρ0`. Default 1e-3 (0.1 %).
    pub density_tolerance: Real,
    /// Skin of the neighbour candidates as a fraction of the kernel support
    /// (a Verlet list, [`neighbours`]): the grid is searched within
    /// `(1 + skin)` supports, and again only once some particle has moved
    /// `skin/2` supports since; in between, every step keeps the candidates
    /// within the support. The pairs are the same as a search every step
    /// (0, also used where a periodic axis is too short for the wider
    /// cells), only their order in a row differs. Default 0.2.
    pub neighbour_skin: Real,
    /// Mean compressive density rate at which the divergence-free solve
    /// stops, as a fraction of `ρ0` per time step (SPlisHSPlasH's
    /// `maxErrorV`). Default 1e-3 (0.1 % per step).
    pub divergence_tolerance: Real,
    /// Relaxation `ω` of the Jacobi update of both solves. The update
    /// divides by the exact diagonal (the factor), but the largest
    /// eigenvalue `λ_max` of factor × matrix exceeds 2 for the cubic spline
    /// at `h = 1.3Δx` (measured on a resting lattice: 2.9 in 2D, 4.7 in 3D;
    /// 2.2 and 2.8 even at SPlisHSPlasH's `h = Δx`), so SPlisHSPlasH's
    /// `ω = 1` overshoots the shortest pressure modes: the solve, which only
    /// raises pressures, leaves them too high and the fluid at rest jitters
    /// and leaks through the walls. `ω λ_max < 2` is needed; default 0.3.
    pub relaxation: Real,
    /// Warm start and update of both solves. Default [`WarmStart::Half`].
    pub warm_start: WarmStart,
    /// Iterations of the constant-density solve done at least. Default 2.
    pub min_density_iterations: u32,
    /// Iterations of the divergence-free solve done at least. Default 2 (1,
    /// SPlisHSPlasH's, measured unstable on `haptic_default`: the step
    /// collapsed within 2 s).
    pub min_divergence_iterations: u32,
    /// Iterations of the constant-density solve done at most. Default 100.
    pub max_density_iterations: u32,
    /// Iterations of the divergence-free solve done at most. Default 100.
    pub max_divergence_iterations: u32,
    /// Kinematic viscosity `ν` (m²/s) of the laminar viscosity. Default
    /// 1e-3, as the scenes' `solver.viscosity` (about the artificial
    /// viscosity of the WCSPH scenes); water itself is 1e-6, below what
    /// the resolution resolves. Without it the stirred `haptic_default`
    /// needed more iterations per step and held a larger density error.
    pub viscosity: Real,
}

impl Default for DfsphParameters {
    fn default() -> Self {
        Self {
            cfl: 0.5,
            dt_max: 5e-3,
            dt_min: 1e-5,
            density_tolerance: 1e-3,
            neighbour_skin: 0.2,
            divergence_tolerance: 1e-3,
            relaxation: 0.3,
            warm_start: WarmStart::Half,
            min_density_iterations: 2,
            min_divergence_iterations: 2,
            max_density_iterations: 100,
            max_divergence_iterations: 100,
            viscosity: 1e-3,
        }
    }
}

/// What the last step did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DfsphStats {
    /// Iterations of the constant-density solve.
    pub density_iterations: u32,
    /// Iterations of the divergence-free solve.
    pub divergence_iterations: u32,
    /// Mean compression `max(ρ_i/ρ0 − 1, 0)` of the summed densities at the
    /// end of the step, over all particles.
    pub mean_density_error: Real,
    /// Largest compression `ρ_i/ρ0 − 1` at the end of the step (0 if none).
    pub max_density_error: Real,
    /// Whether the step searched the grid for neighbour candidates (else
    /// it kept those of an earlier step).
    pub searched: bool,
    /// Particles whose rows the step searched alone, having moved half
    /// the skin since the last search (0 when it searched them all).
    pub patched: u32,
}

/// Cost of searching one mover's row in a [`Renewal::Patch`] against that
/// of one particle's row in a full [`Renewal::Search`] (the grid rebuilt,
/// the particles reordered and every row searched), measured on
/// `haptic_default` widened to 4,992 particles and stirred by a probe:
/// 1.7 µs per mover against 0.54 µs per particle. Patches go on while the
/// movers they searched since the last search, this one included, cost
/// less than one full search: the average renewal cost per step of a
/// mover set growing steadily is then least (a search costs `S`, the
/// patches of `T` steps `c r T²/2` for `r` new movers per step, and
/// `(S + c r T²/2)/T` is least where the two are equal).
pub const PATCH_COST: usize = 3;

/// How a step renews the neighbour lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Renewal {
    /// Grid rebuilt, particles reordered, every row searched.
    Search,
    /// Only the rows of the [`Movers`] searched again.
    Patch,
    /// The candidates of the last search kept.
    Keep,
}

/// The two pressure solves of a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Solve {
    /// Constant density, before the drift.
    Density,
    /// Divergence-free, after the drift.
    Divergence,
}

/// Per-particle state of the solver, in the particles' current order.
#[derive(Clone, Debug, Default)]
struct ParticleData<const D: usize> {
    /// Density ratio `ρ/ρ0` by summation.
    rho_hat: Vec<Real>,
    /// DFSPH factor (m²).
    factor: Vec<Real>,
    /// `Σ_j ∇W_ij` over the fluid neighbours (1/m^(D+1)).
    fluid_grad: Vec<VecD<D>>,
    /// `Σ_k V_k ∇W_ik` over the boundary neighbours (1/m).
    boundary_grad: Vec<VecD<D>>,
    /// Constant-density pressure `β` times `dt²` of its step, the warm
    /// start (m², `dt`-independent).
    kappa: Vec<Real>,
    /// Divergence-free pressure `β_v` times `dt` of its step (m²/s).
    kappa_v: Vec<Real>,
    /// Pressure unknown `β` of the running solve (m²/s²).
    beta: Vec<Real>,
    /// Source term of the running solve.
    source: Vec<Real>,
    /// Pressure acceleration of the running solve (m/s²), in lanes.
    accel: Vec<Quad>,
    /// The velocities at the running solve's start (m/s), in lanes: its
    /// source's field.
    velocity: Vec<Quad>,
}

/// The DFSPH solver: its parameters, static boundary and scratch memory.
/// The fluid particles are handed to every call.
#[derive(Clone, Debug)]
pub struct Dfsph<const D: usize> {
    /// Solver parameters.
    pub params: DfsphParameters,
    kernel: CubicSpline<D>,
    rest_density: Real,
    /// The scene's grid geometry (cells of the kernel support): the moving
    /// solids' grid, the periodic wrap.
    spec: GridSpec<D>,
    /// Radius of the candidate search, the support plus the skin (m).
    search_radius: Real,
    boundary: StaticBoundary<D>,
    solids: MovingBoundary<D>,
    /// The fluid's grid at the last search, of cells of at least
    /// `search_radius`; the static boundary's grid has the same geometry.
    grid: CellGrid<D>,
    lists: Neighbours<D>,
    /// Positions at the last search, in the particles' current order (m).
    searched_at: Vec<VecD<D>>,
    /// Squared displacement of each particle since the last search (m²).
    moved2: Vec<Real>,
    /// The particles that moved half the skin since the last search.
    movers: Movers,
    /// Rows searched by the patches since the last search.
    patched_rows: usize,
    data: ParticleData<D>,
    scratch: Scratch<D>,
    scalar_scratch: Vec<Real>,
    /// Per-task partial sums of the wall and solid forces.
    force_scratch: Vec<VecD<D>>,
    /// The positions and velocities in lanes for the viscosity
    /// ([`viscosity::add_viscosity`]).
    viscosity_lanes: [Vec<Quad>; 2],
    wall_forces: Vec<VecD<D>>,
    solid_forces: Vec<VecD<D>>,
    stats: DfsphStats,
    last_dt: Real,
}

impl<const D: usize> Dfsph<D> {
    /// A solver for a fluid of rest density `rest_density` (kg/m³) in the
    /// neighbour grid `spec`, with static boundary particles at
    /// `boundary_positions`, each on wall `boundary_wall[k] < wall_count`.
    pub fn new(
        params: DfsphParameters,
        kernel: CubicSpline<D>,
        spec: GridSpec<D>,
        rest_density: Real,
        boundary_positions: Vec<VecD<D>>,
        boundary_wall: Vec<u16>,
        wall_count: usize,
    ) -> Self {
        assert!(
            boundary_wall.iter().all(|&w| (w as usize) < wall_count),
            "boundary wall index out of range"
        );
        let (search_radius, search_spec) = search_grid(&spec, &kernel, params.neighbour_skin);
        Self {
            params,
            kernel,
            rest_density,
            spec,
            search_radius,
            boundary: StaticBoundary::new(boundary_positions, boundary_wall, &kernel, search_spec),
            solids: MovingBoundary::new(spec),
            grid: CellGrid::new(search_spec),
            lists: Neighbours::default(),
            searched_at: Vec::new(),
            moved2: Vec::new(),
            movers: Movers::default(),
            patched_rows: 0,
            data: ParticleData::default(),
            scratch: Scratch::default(),
            scalar_scratch: Vec::new(),
            force_scratch: Vec::new(),
            viscosity_lanes: Default::default(),
            wall_forces: vec![VecD::<D>::zeros(); wall_count],
            solid_forces: Vec::new(),
            stats: DfsphStats::default(),
            last_dt: params.dt_max as Real,
        }
    }

    /// The static boundary (positions, Akinci volumes, walls).
    pub fn boundary(&self) -> &StaticBoundary<D> {
        &self.boundary
    }

    /// Adds a rigid solid sampled by boundary particles at `offsets` from its
    /// centre (m), starting at `pose`, to the pressure solve; returns its
    /// index (solids are numbered in the order they are added).
    pub fn add_solid(&mut self, offsets: Vec<VecD<D>>, pose: SolidPose<D>) -> usize {
        self.solid_forces.push(VecD::<D>::zeros());
        self.solids.add(offsets, pose, &self.kernel)
    }

    /// The moving solids (positions, Akinci volumes).
    pub fn solids(&self) -> &MovingBoundary<D> {
        &self.solids
    }

    /// Sets the pose of solid `solid` over the next step: its velocity acts
    /// in the step's solves, its position from the neighbour rebuild after
    /// the drift (the solve before the drift sees it where the last step's
    /// rebuild placed it, at the start of the step).
    pub fn set_solid_pose(&mut self, solid: usize, pose: SolidPose<D>) {
        self.solids.set_pose(solid, pose);
    }

    /// Bins and reorders the particles, builds the neighbour lists and
    /// computes densities and factors of the starting configuration.
    pub fn prepare(&mut self, particles: &mut FluidParticles<D>) {
        let n = particles.len();
        let d = &mut self.data;
        d.kappa.resize(n, 0.0);
        d.kappa_v.resize(n, 0.0);
        self.rebuild(particles, Renewal::Search);
    }

    /// Advances the particles by `dt` (s), Bender & Koschier 2017, Alg. 1.
    pub fn step(
        &mut self,
        particles: &mut FluidParticles<D>,
        dt: Real,
        external: &mut dyn ExternalForces<D>,
    ) {
        let n = particles.len();
        assert_eq!(self.data.rho_hat.len(), n, "prepare() before step()");
        self.last_dt = dt;
        let volume = particles.mass / self.rest_density;
        self.wall_forces
            .iter_mut()
            .for_each(|f| *f = VecD::<D>::zeros());
        self.solid_forces
            .iter_mut()
            .for_each(|f| *f = VecD::<D>::zeros());

        // ---- Non-pressure accelerations, v* = v + dt a ----
        particles
            .accelerations
            .iter_mut()
            .for_each(|a| *a = VecD::<D>::zeros());
        external.add(
            &particles.positions,
            &particles.velocities,
            particles.mass,
            dt,
            &mut particles.accelerations,
        );
        viscosity::add_viscosity(
            self.params.viscosity,
            self.kernel.h(),
            volume,
            &self.spec,
            &self.lists.fluid,
            &particles.positions,
            &particles.velocities,
            &self.data.rho_hat,
            &mut particles.accelerations,
            &mut self.viscosity_lanes,
        );
        kick(&mut particles.velocities, &particles.accelerations, dt);
        // ---- Constant-density solve ----
        let density = self.pressure_solve(Solve::Density, particles, volume, dt);
        self.stats.density_iterations = density.iterations;

        // ---- Drift, neighbours, densities and factors ----
        let spec = self.spec;
        let searched_at = &self.searched_at;
        self.moved2.resize(n, 0.0);
        let moved = particles
            .positions
            .par_iter_mut()
            .zip(particles.velocities.par_iter())
            .zip(self.moved2.par_iter_mut())
            .enumerate()
            .with_min_len(MIN_CHUNK)
            .map(|(i, ((x, v), d2))| {
                *x += v * dt;
                spec.wrap(x);
                *d2 = searched_at
                    .get(i)
                    .map_or(Real::INFINITY, |x0| (*x - x0).norm_squared());
                *d2
            })
            .reduce(|| 0.0, Real::max);
        let renewal = self.renewal(moved);
        self.rebuild(particles, renewal);

        // ---- Divergence-free solve ----
        let divergence = self.pressure_solve(Solve::Divergence, particles, volume, dt);
        self.stats.divergence_iterations = divergence.iterations;
        self.measure_density_error();
    }

    /// How the neighbour lists are renewed after a drift in which a
    /// particle moved `sqrt(moved)` at most since the last search: kept
    /// below half the skin; beyond it, only the movers' rows searched
    /// while no axis is periodic and the patches since the last search,
    /// this one included, cost less than a full search ([`PATCH_COST`]);
    /// else a full search.
    fn renewal(&mut self, moved: Real) -> Renewal {
        let n = self.moved2.len();
        let half_skin = 0.5 * (self.search_radius - self.kernel.support());
        if self.searched_at.len() != n || half_skin <= 0.0 {
            return Renewal::Search;
        }
        if moved < half_skin * half_skin {
            return Renewal::Keep;
        }
        if self.grid.spec().periodic.contains(&true) {
            return Renewal::Search;
        }
        self.movers.mark(&self.moved2, half_skin * half_skin);
        let rows = self.patched_rows + self.movers.list.len();
        if rows * PATCH_COST < n {
            Renewal::Patch
        } else {
            Renewal::Search
        }
    }

    /// One of the two pressure solves, `which`: its source and warm start,
    /// the relaxed Jacobi ([`solve`]), the applied pressure and the stored
    /// warm start of the next step (`β` times the solve's time factor).
    ///
    /// * [`Solve::Density`], the constant-density solve (Bender & Koschier
    ///   2017, Alg. 3): source `1 − ρ̂*` with the predicted
    ///   `ρ̂* = ρ̂ + dt Dρ̂/Dt`, time factor `dt²`.
    /// * [`Solve::Divergence`], the divergence-free solve (Alg. 2): source
    ///   `−max(Dρ̂/Dt, 0)`, time factor `dt`; particles with too few
    ///   neighbours (a free surface, SPlisHSPlasH's rule: 20 in 3D, 7 in
    ///   2D) take no part.
    ///
    /// `Dρ̂/Dt` is the continuity equation with the boundary's motion,
    /// `Σ_j V (v_i − v_j)·∇W_ij + Σ_k V_k (v_i − v_k)·∇W_ik`: static walls
    /// have `v_k = 0`, a moving solid its own velocity.
    fn pressure_solve(
        &mut self,
        which: Solve,
        particles: &mut FluidParticles<D>,
        volume: Real,
        dt: Real,
    ) -> solve::Outcome {
        let p = &self.params;
        let settings = match which {
            Solve::Density => Settings {
                scale: dt * dt,
                tolerance: p.density_tolerance,
                min_iterations: p.min_density_iterations,
                max_iterations: p.max_density_iterations,
                min_neighbours: 0,
                relaxation: p.relaxation,
                projected: p.warm_start == WarmStart::Full,
            },
            Solve::Divergence => Settings {
                scale: dt,
                tolerance: p.divergence_tolerance / dt,
                min_iterations: p.min_divergence_iterations,
                max_iterations: p.max_divergence_iterations,
                min_neighbours: if D == 3 { 20 } else { 7 },
                relaxation: p.relaxation,
                projected: p.warm_start == WarmStart::Full,
            },
        };
        let warm = p.warm_start;
        let ParticleData {
            rho_hat,
            factor,
            fluid_grad,
            boundary_grad,
            kappa,
            kappa_v,
            beta,
            source,
            accel,
            velocity,
        } = &mut self.data;
        let ops = Operators {
            lists: &self.lists,
            volume,
            fluid_grad,
            boundary_grad,
        };
        let solids = &self.solids;
        let solid_flux = |i: usize| -> Real {
            ops.lists
                .solid
                .of(i)
                .pairs::<D>()
                .map(|(k, _, gik)| solids.volumes[k] * solids.velocity(k).dot(&gik))
                .sum()
        };
        let last = match which {
            Solve::Density => kappa,
            Solve::Divergence => kappa_v,
        };
        velocity.clear();
        velocity.extend(particles.velocities.iter().map(Quad::from_vec));
        let v = &*velocity;
        let inv_scale = 1.0 / settings.scale;
        source
            .par_iter_mut()
            .zip(beta.par_iter_mut())
            .zip(last.par_iter())
            .enumerate()
            .with_min_len(MIN_CHUNK)
            .for_each(|(i, ((s, b), &last))| {
                let (src, loaded) = match which {
                    Solve::Density => {
                        let rate = ops.density_rate(v, i) - solid_flux(i);
                        let predicted = rho_hat[i] + dt * rate;
                        (1.0 - predicted, predicted > 1.0)
                    }
                    Solve::Divergence => {
                        let rate = if ops.lists.count(i) < settings.min_neighbours {
                            0.0
                        } else {
                            (ops.density_rate(v, i) - solid_flux(i)).max(0.0)
                        };
                        (-rate, rate > 0.0)
                    }
                };
                *s = src;
                *b = warm.start(last * inv_scale, loaded);
            });
        let outcome = solve(&ops, source, factor, beta, accel, &settings);
        self.finish_solve(particles, volume, dt);
        let d = &mut self.data;
        // `β dt²` as `(β dt) dt`, `β dt` as `(β dt) 1`.
        let (last, tail) = match which {
            Solve::Density => (&mut d.kappa, dt),
            Solve::Divergence => (&mut d.kappa_v, 1.0),
        };
        last.par_iter_mut()
            .zip(d.beta.par_iter())
            .with_min_len(MIN_CHUNK)
            .for_each(|(k, b)| *k = b * dt * tail);
        outcome
    }

    /// Applies the solved pressure: `v += dt a_p`, adds `a_p` to the step's
    /// accelerations and its reaction to the wall and solid forces.
    fn finish_solve(&mut self, particles: &mut FluidParticles<D>, volume: Real, dt: Real) {
        let d = &self.data;
        particles
            .velocities
            .par_iter_mut()
            .zip(particles.accelerations.par_iter_mut())
            .zip(d.accel.par_iter())
            .with_min_len(MIN_CHUNK)
            .for_each(|((v, a), ap)| {
                let ap = ap.vec::<D>();
                *v += ap * dt;
                *a += ap;
            });
        let ops = Operators {
            lists: &self.lists,
            volume,
            fluid_grad: &d.fluid_grad,
            boundary_grad: &d.boundary_grad,
        };
        let wall = &self.boundary.wall;
        ops.add_boundary_forces(
            &self.lists.boundary,
            &self.boundary.volumes,
            |k| wall[k] as usize,
            &d.beta,
            particles.mass,
            &mut self.wall_forces,
            &mut self.force_scratch,
        );
        let solids = &self.solids;
        ops.add_boundary_forces(
            &self.lists.solid,
            &solids.volumes,
            |k| solids.owner(k),
            &d.beta,
            particles.mass,
            &mut self.solid_forces,
            &mut self.force_scratch,
        );
    }

    /// The neighbour lists at the current positions, and densities and
    /// factors. A [`Renewal::Search`] first rebuilds the grid, reorders the
    /// particles and the warm starts with it and searches the fluid and
    /// static boundary candidates ([`neighbours::PairList::search`]); a
    /// [`Renewal::Patch`] searches the movers' rows alone
    /// ([`neighbours::PairList::patch`]: an unmoved particle is less than
    /// half the skin from where the grid binned it). Always places the
    /// moving solids at their poses and searches theirs, and keeps the
    /// candidates within the support. (Densities and factors are
    /// recomputed, not permuted.)
    fn rebuild(&mut self, particles: &mut FluidParticles<D>, renewal: Renewal) {
        let n = particles.len();
        let d = &mut self.data;
        self.stats.patched = 0;
        if renewal == Renewal::Patch {
            let x = &particles.positions;
            let radius = self.search_radius;
            let lists = &mut self.lists;
            lists
                .fluid
                .patch(x, &self.grid, x, radius, &self.movers, true);
            let walls = &self.boundary;
            lists.boundary.patch(
                x,
                &walls.grid,
                &walls.positions,
                radius,
                &self.movers,
                false,
            );
            self.stats.patched = self.movers.list.len() as u32;
            self.patched_rows += self.movers.list.len();
        }
        if renewal == Renewal::Search {
            self.patched_rows = 0;
            self.grid.rebuild(&particles.positions);
            let order = self.grid.order();
            particles.reorder(order, &mut self.scratch);
            permute(&mut d.kappa, order, &mut self.scalar_scratch);
            permute(&mut d.kappa_v, order, &mut self.scalar_scratch);
            self.searched_at.clear();
            self.searched_at.extend_from_slice(&particles.positions);
            self.lists.fluid.search(
                &particles.positions,
                &self.grid,
                &particles.positions,
                self.search_radius,
                true,
            );
            self.lists.boundary.search(
                &particles.positions,
                &self.boundary.grid,
                &self.boundary.positions,
                self.search_radius,
                false,
            );
        }
        self.stats.searched = renewal == Renewal::Search;
        d.rho_hat.resize(n, 0.0);
        d.factor.resize(n, 0.0);
        d.fluid_grad.resize(n, VecD::<D>::zeros());
        d.boundary_grad.resize(n, VecD::<D>::zeros());
        d.beta.resize(n, 0.0);
        d.source.resize(n, 0.0);
        d.accel.resize(n, Quad::default());
        let x = &particles.positions;
        self.lists.fluid.refresh(x, x, &self.kernel);
        self.lists
            .boundary
            .refresh(x, &self.boundary.positions, &self.kernel);
        if !self.solids.is_empty() {
            self.solids.place();
        }
        let solid = &mut self.lists.solid;
        solid.search(
            x,
            &self.solids.grid,
            &self.solids.positions,
            self.kernel.support(),
            false,
        );
        solid.refresh(x, &self.solids.positions, &self.kernel);
        density_and_factor(
            &self.lists,
            particles.mass / self.rest_density,
            &self.boundary.volumes,
            &self.solids.volumes,
            self.kernel.w(0.0),
            &mut d.rho_hat,
            &mut d.factor,
            &mut d.fluid_grad,
            &mut d.boundary_grad,
        );
        let rho0 = self.rest_density;
        particles
            .densities
            .par_iter_mut()
            .zip(d.rho_hat.par_iter())
            .with_min_len(MIN_CHUNK)
            .for_each(|(rho, r)| *rho = r * rho0);
    }

    /// Mean and largest compression of the summed densities.
    fn measure_density_error(&mut self) {
        let r = &self.data.rho_hat;
        let (sum, max) = r
            .par_iter()
            .with_min_len(MIN_CHUNK)
            .map(|&x| {
                let e = (x - 1.0).max(0.0);
                (e as f64, e)
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1.max(b.1)));
        self.stats.mean_density_error = (sum / r.len().max(1) as f64) as Real;
        self.stats.max_density_error = max;
    }

    /// Time step (s): `cfl · 0.4 · Δx / max|v_i|` with `Δx = (m/ρ0)^(1/D)`,
    /// bounded by `dt_min` and `dt_max` (`dt_max` at rest).
    pub fn dt_limit(&self, particles: &FluidParticles<D>) -> f64 {
        let spacing = ((particles.mass / self.rest_density) as f64).powf(1.0 / D as f64);
        let v_max = particles
            .velocities
            .par_iter()
            .with_min_len(MIN_CHUNK)
            .map(|v| v.norm())
            .reduce(|| 0.0, Real::max) as f64;
        let p = &self.params;
        if v_max <= 0.0 {
            return p.dt_max;
        }
        (p.cfl as f64 * 0.4 * spacing / v_max).clamp(p.dt_min, p.dt_max)
    }

    /// Pressure `p_i = (β_i + β_v,i) ρ_i²/ρ0` (Pa) of every particle,
    /// current order: the pressures of both solves of the last step, each
    /// held over the whole step.
    pub fn pressures(&self, particles: &FluidParticles<D>) -> Vec<Real> {
        let dt = self.last_dt;
        let d = &self.data;
        let rho0 = self.rest_density;
        particles
            .densities
            .iter()
            .zip(d.kappa.iter().zip(&d.kappa_v))
            .map(|(rho, (k, kv))| (k / (dt * dt) + kv / dt) * rho * rho / rho0)
            .collect()
    }

    /// Iterations and density errors of the last step.
    pub fn last_step(&self) -> DfsphStats {
        self.stats
    }

    /// Pressure force (N, or N/m in 2D) of the fluid on each boundary wall
    /// over the last step (both solves).
    pub fn wall_forces(&self) -> &[VecD<D>] {
        &self.wall_forces
    }

    /// Pressure force (N, or N/m in 2D) of the fluid on each moving solid
    /// over the last step (both solves), in the order they were added.
    pub fn solid_forces(&self) -> &[VecD<D>] {
        &self.solid_forces
    }
}

/// The radius of the candidate search (m), the kernel support times
/// `1 + skin`, and the grid of `spec`'s box and periodic axes with cells of
/// at least that radius over `spec.reach`; the support and `spec` itself
/// where a periodic axis would have too few of the wider cells.
fn search_grid<const D: usize>(
    spec: &GridSpec<D>,
    kernel: &CubicSpline<D>,
    skin: Real,
) -> (Real, GridSpec<D>) {
    let radius = kernel.support() * (1.0 + skin.max(0.0));
    let cell = radius / spec.reach as Real;
    let period = spec.period();
    let fits = (0..D)
        .filter(|&k| spec.periodic[k])
        .all(|k| (period[k] / cell).floor() as i32 > 2 * spec.reach);
    if !fits || radius <= kernel.support() {
        return (kernel.support(), *spec);
    }
    let wide = GridSpec::new(
        spec.origin,
        spec.origin + period,
        radius,
        spec.periodic,
        spec.reach,
    );
    (radius, wide)
}

/// `v += dt a`.
fn kick<const D: usize>(velocities: &mut [VecD<D>], accelerations: &[VecD<D>], dt: Real) {
    velocities
        .par_iter_mut()
        .zip(accelerations.par_iter())
        .with_min_len(MIN_CHUNK)
        .for_each(|(v, a)| *v += a * dt);
}
