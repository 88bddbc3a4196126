//! The fluid methods compared (issue 12, item 5): the paper's WCSPH against
//! DFSPH at matched resolutions, each accuracy measure beside what it cost
//! in wall-clock seconds per simulated second.
//!
//! - **Dam break**: the 2D surge front against Martin & Moyce (1952), as
//!   [`dam_break::measure`] measures it (boundary particles).
//! - **Tank at rest**: the 2D dam-break column held by a wall at `x = a`
//!   (`walls.0.max = [a, 3a]`), its mean pressure per depth bin against
//!   `ρ0 g d` ([`HydrostaticProfile`], the profile of
//!   `tests/tests/physics_tank_at_rest.rs`) over the last fifth of the run.
//! - **Held probe**: `haptic_wcsph`'s 3 cm probe lowered at 0.25 m/s and
//!   held with its centre [`PROBE_DEPTH`] under the surface; the time
//!   average of the vertical fluid force the world reports for it (the
//!   contact model's `f0`) against Archimedes' `ρ0 g V`.
//!
//! Every run also reports the mean and largest density error per step
//! ([`step_density_error`]) and the pressure-solve iterations per step (0
//! for WCSPH). Both methods run with [`method_overrides`] (DFSPH at a 1 ms
//! step bound) and, in the 2D scenes, [`H_OVER_SPACING_2D`].

use super::dam_break::{self, Case, Run};
use super::sweeps::{Size, percent_or_dash, spacing_override, wall_override};
use crate::offline::bench::method_overrides;
use crate::runtime::{SceneSimulation, Simulation};
use crate::scene::{self, LoadedScene, WallShape};
use crate::sim::VecD;
use crate::sim::fluid::PressureSolveTally;
use crate::validation::{DepthBin, HydrostaticProfile, step_density_error};
use anyhow::{Context, Result, bail};
use nalgebra::Vector3;
use serde::Serialize;
use std::f64::consts::PI;
use std::time::Instant;

/// The smoothing length of both methods in the 2D scenes: the solver's
/// default `h = 1.3Δx`, at which DFSPH's Jacobi relaxation (0.3) is tuned,
/// in place of the dam break's 1.5. At 1.5 the DFSPH column at rest in the
/// tank erupted (measured at `Δx` = 1 cm and 5 mm: particles thrown 1-4 m
/// up within 0.5 s, with relaxation 0.3, 0.2 and 0.1 alike); at 1.3 it
/// stays in its tank.
pub const H_OVER_SPACING_2D: &str = "solver.h_over_spacing=1.3";

/// The methods compared, as `solver.method` names.
pub const METHODS: [&str; 2] = ["wcsph", "dfsph"];

/// Fluid spacings (m) of the dam break and the tank, quick and full
/// (`a/Δx` = 10, 20, 40 with `a = 0.1 m`).
const SPACINGS_2D: (&[f64], &[f64]) = (&[0.01, 0.005], &[0.01, 0.005, 0.0025]);
/// Fluid spacings (m) of the held probe, quick and full (probe radius 1.5,
/// 2 and 3 spacings).
const PROBE_SPACINGS: (&[f64], &[f64]) = (&[0.01, 0.0075], &[0.01, 0.0075, 0.005]);
/// Simulated seconds of a tank run, quick and full.
const TANK_SECONDS: (f64, f64) = (0.3, 1.0);
/// Simulated seconds of a probe run, quick and full; the force is averaged
/// over the last [`PROBE_WINDOW`] of it.
const PROBE_SECONDS: (f64, f64) = (0.8, 1.5);
/// Averaging window of the probe force (s).
pub const PROBE_WINDOW: f64 = 0.4;
/// Depth bins of the tank's pressure profile, and the fewest samples a bin
/// needs to count.
const TANK_BINS: (usize, usize) = (5, 10);

/// The probe scene, its probe's speed limit on the way down (m/s) and the
/// depth of the held probe's centre below the resting surface (m):
/// `haptic_wcsph`'s water is 6 cm deep and its probe 1.5 cm in radius, so
/// the probe is held 1.5 cm from the surface and from the floor.
pub const PROBE_SCENE: &str = "haptic_wcsph";
const PROBE_SPEED: f64 = 0.25;
/// Depth of the held probe's centre below the resting surface (m).
pub const PROBE_DEPTH: f64 = 0.03;

/// Pressure-solve iterations and density error per step of one run.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct SolveSummary {
    /// Iterations of both pressure solves per step (0 for WCSPH).
    pub iterations_per_step: f64,
    /// Mean over the steps of the mean compression `max(ρ/ρ0 − 1, 0)`.
    pub mean_density_error: f64,
    /// Largest `ρ/ρ0 − 1` of any particle at the end of any step.
    pub max_density_error: f64,
}

impl SolveSummary {
    /// The summary of `tally`'s steps.
    pub fn of(tally: &PressureSolveTally) -> Self {
        Self {
            iterations_per_step: tally.iterations_per_step(),
            mean_density_error: tally.mean_density_error(),
            max_density_error: tally.max_density_error,
        }
    }
}

/// One dam-break run of a method.
#[derive(Clone, Debug, Serialize)]
pub struct DamBreakRun {
    /// `solver.method`.
    pub method: String,
    /// The run.
    pub run: Run,
}

/// One tank-at-rest run of a method.
#[derive(Clone, Debug, Serialize)]
pub struct TankRun {
    /// `solver.method`.
    pub method: String,
    /// The scene and overrides.
    pub case: Case,
    /// Fluid spacing (m).
    pub spacing: f64,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Solver steps.
    pub steps: u64,
    /// Simulated seconds reached.
    pub sim_seconds: f64,
    /// Wall-clock seconds of the stepping loop.
    pub wall_seconds: f64,
    /// The depth bins of the last fifth of the run.
    pub bins: Vec<DepthBin>,
    /// Largest `|p − ρ0 g d| / ρ0 g d` over the bins (None: no bin, or the
    /// run diverged).
    pub pressure_error: Option<f64>,
    /// Iterations and density error per step.
    pub solve: SolveSummary,
    /// Whether the divergence guard stopped the run.
    pub diverged: bool,
}

/// One held-probe run of a method.
#[derive(Clone, Debug, Serialize)]
pub struct ProbeRun {
    /// `solver.method`.
    pub method: String,
    /// The scene and overrides.
    pub case: Case,
    /// Fluid spacing (m).
    pub spacing: f64,
    /// Probe radius over the spacing.
    pub radius_over_spacing: f64,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Solver steps.
    pub steps: u64,
    /// Simulated seconds reached.
    pub sim_seconds: f64,
    /// Wall-clock seconds of the stepping loop.
    pub wall_seconds: f64,
    /// Time average of the vertical fluid force on the probe over the last
    /// [`PROBE_WINDOW`] (N).
    pub force_z: f64,
    /// Archimedes' `ρ0 g V` of the probe (N).
    pub buoyancy: f64,
    /// `(F_z − ρ0 g V) / ρ0 g V` (None if the run diverged).
    pub error: Option<f64>,
    /// Iterations and density error per step.
    pub solve: SolveSummary,
    /// Whether the divergence guard stopped the run.
    pub diverged: bool,
}

impl TankRun {
    /// Wall-clock seconds per simulated second.
    pub fn cost(&self) -> f64 {
        self.wall_seconds / self.sim_seconds.max(f64::MIN_POSITIVE)
    }
}

impl ProbeRun {
    /// Wall-clock seconds per simulated second.
    pub fn cost(&self) -> f64 {
        self.wall_seconds / self.sim_seconds.max(f64::MIN_POSITIVE)
    }
}

/// The whole comparison.
#[derive(Clone, Debug, Serialize)]
pub struct MethodComparison {
    /// Dam-break runs, by spacing then method.
    pub dam_break: Vec<DamBreakRun>,
    /// Tank-at-rest runs, by spacing then method.
    pub tank: Vec<TankRun>,
    /// Held-probe runs, by spacing then method.
    pub probe: Vec<ProbeRun>,
}

/// The quick or the full value of a `(quick, full)` pair.
fn pick<T: Copy>(size: Size, pair: (T, T)) -> T {
    if size.quick { pair.0 } else { pair.1 }
}

/// The overrides of a 2D run at spacing `dx` (m) with `method`: particle
/// walls, [`H_OVER_SPACING_2D`], the method's own and `extra`.
fn overrides_2d(dx: f64, method: &str, extra: &[&str]) -> Result<Vec<String>> {
    let mut overrides = vec![
        spacing_override(dx),
        wall_override("particles"),
        H_OVER_SPACING_2D.to_owned(),
    ];
    overrides.extend(extra.iter().map(|s| (*s).to_owned()));
    overrides.extend(method_overrides(method)?);
    Ok(overrides)
}

/// Runs the comparison.
pub fn compare(size: Size) -> Result<MethodComparison> {
    let mut out = MethodComparison {
        dam_break: Vec::new(),
        tank: Vec::new(),
        probe: Vec::new(),
    };
    for &dx in pick(size, SPACINGS_2D) {
        for method in METHODS {
            let overrides = overrides_2d(dx, method, &[])?;
            let run =
                dam_break::measure(&Case::new("dam_break_2d", &overrides), size.budget_seconds)?;
            log::info!(
                "{method} dam break a/Δx = {:.0}: front error {}, {:.2} wall s per sim s, {}",
                run.a_over_dx,
                percent_or_dash(run.front_error),
                run.cost(),
                run.status.word()
            );
            out.dam_break.push(DamBreakRun {
                method: method.to_owned(),
                run,
            });
        }
    }
    let tank_seconds = pick(size, TANK_SECONDS);
    for &dx in pick(size, SPACINGS_2D) {
        for method in METHODS {
            let overrides = overrides_2d(dx, method, &["walls.0.max=[0.1,0.3]"])?;
            let run = tank(method, Case::new("dam_break_2d", &overrides), tank_seconds)?;
            log::info!(
                "{method} tank Δx = {dx}: pressure error {}, density error {:.3} % mean, {:.2} wall s per sim s",
                percent_or_dash(run.pressure_error),
                100.0 * run.solve.mean_density_error,
                run.cost()
            );
            out.tank.push(run);
        }
    }
    let probe_seconds = pick(size, PROBE_SECONDS);
    for &dx in pick(size, PROBE_SPACINGS) {
        for method in METHODS {
            let mut overrides = vec![
                spacing_override(dx),
                format!("probe.max_speed={PROBE_SPEED}"),
            ];
            overrides.extend(method_overrides(method)?);
            let run = probe(method, Case::new(PROBE_SCENE, &overrides), probe_seconds)?;
            log::info!(
                "{method} held probe Δx = {dx}: F_z {:.4} N against ρgV {:.4} N, {:.2} wall s per sim s",
                run.force_z,
                run.buoyancy,
                run.cost()
            );
            out.probe.push(run);
        }
    }
    Ok(out)
}

/// `ρ0` (kg/m³) and `|g|` (m/s²) of a scene.
fn density_and_gravity(loaded: &LoadedScene) -> Result<(f64, f64)> {
    let rho0 = loaded
        .scene
        .fluid
        .as_ref()
        .map(|f| f.density)
        .with_context(|| format!("{}: no [fluid]", loaded.origin))?;
    let g = loaded
        .scene
        .effects
        .gravity
        .as_ref()
        .map(|g| g.iter().map(|c| c * c).sum::<f64>().sqrt())
        .with_context(|| format!("{}: no gravity", loaded.origin))?;
    Ok((rho0, g))
}

/// Runs the tank `case` (2D) for `seconds` and measures its profile.
fn tank(method: &str, case: Case, seconds: f64) -> Result<TankRun> {
    let loaded = scene::builtin(&case.scene, &case.overrides)?;
    let (rho0, g) = density_and_gravity(&loaded)?;
    let Some(WallShape::Box { min, max, .. }) = loaded.scene.walls.first().map(|w| &w.shape) else {
        bail!("{}: the tank is wall 0, a box", loaded.origin);
    };
    let (min, max) = (
        VecD::<2>::from_column_slice(min),
        VecD::<2>::from_column_slice(max),
    );
    let mut world = scene::build_world::<2>(&loaded)
        .map_err(anyhow::Error::from)
        .context("tank")?;
    let mut profile = HydrostaticProfile::<2>::new(TANK_BINS.0, min, max);
    let mut tally = PressureSolveTally::default();
    let mut diverged = false;
    let start = Instant::now();
    while world.time < seconds {
        world.step();
        if world.diverged().is_some() {
            diverged = true;
            break;
        }
        let Some(fluid) = &world.fluid else {
            bail!("{}: no fluid", loaded.origin);
        };
        tally.add(&step_density_error(fluid, rho0));
        if world.time > 0.8 * seconds {
            profile.add(fluid);
        }
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    let bins = profile.bins(rho0, g, TANK_BINS.1);
    let pressure_error = (!diverged && !bins.is_empty())
        .then(|| bins.iter().map(|b| b.error.abs()).fold(0.0, f64::max));
    Ok(TankRun {
        method: method.to_owned(),
        spacing: loaded.scene.fluid.as_ref().map_or(0.0, |f| f.spacing),
        case,
        fluid_particles: world.fluid_particle_count(),
        steps: world.steps,
        sim_seconds: world.time,
        wall_seconds,
        bins,
        pressure_error,
        solve: SolveSummary::of(&tally),
        diverged,
    })
}

/// Runs the probe `case` for `seconds`: the probe heads from its parking
/// place to [`PROBE_DEPTH`] under the resting surface at once (at the
/// scene's speed limit) and is held there.
fn probe(method: &str, case: Case, seconds: f64) -> Result<ProbeRun> {
    let loaded = scene::builtin(&case.scene, &case.overrides)?;
    let (rho0, g) = density_and_gravity(&loaded)?;
    let (Some(fluid), Some(spec)) = (&loaded.scene.fluid, &loaded.scene.probe) else {
        bail!("{}: a held probe needs [fluid] and [probe]", loaded.origin);
    };
    let surface = fluid
        .blocks
        .iter()
        .map(|b| b.max[2])
        .fold(f64::NEG_INFINITY, f64::max);
    let (spacing, radius) = (fluid.spacing, spec.radius);
    let buoyancy = rho0 * g * 4.0 / 3.0 * PI * radius.powi(3);
    let mut sim = SceneSimulation::new(loaded.clone())?;
    sim.set_probe_target(
        0,
        Vector3::new(0.0, 0.0, surface - PROBE_DEPTH),
        Vector3::zeros(),
    );
    let mut tally = PressureSolveTally::default();
    let (mut impulse, mut window) = (0.0, 0.0);
    let mut diverged = false;
    let start = Instant::now();
    while sim.sim_time() < seconds {
        let dt = sim.step();
        if sim.diverged().is_some() {
            diverged = true;
            break;
        }
        if let Some(fluid) = &sim.world().fluid {
            tally.add(&step_density_error(fluid, rho0));
        }
        if sim.sim_time() > seconds - PROBE_WINDOW {
            impulse += sim.contact_model(0).f0.z * dt;
            window += dt;
        }
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    let force_z = impulse / window.max(f64::MIN_POSITIVE);
    let world = sim.world();
    Ok(ProbeRun {
        method: method.to_owned(),
        case,
        spacing,
        radius_over_spacing: radius / spacing,
        fluid_particles: world.fluid_particle_count(),
        steps: world.steps,
        sim_seconds: world.time,
        wall_seconds,
        force_z,
        buoyancy,
        error: (!diverged && window > 0.0).then(|| (force_z - buoyancy) / buoyancy),
        solve: SolveSummary::of(&tally),
        diverged,
    })
}
