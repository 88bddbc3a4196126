//! One measured dam-break run: the surge front against Martin & Moyce
//! (1952) and what it cost, with the ways a run can fail (NaN, particles
//! leaving the tank, front error blowing up, wall-clock budget exceeded).

use super::methods::SolveSummary;
use crate::scene::WallShape;
use crate::scene::{self, LoadedScene};
use crate::sim::body::Dim;
use crate::sim::fluid::PressureSolveTally;
use crate::sim::world::World;
use crate::validation::{
    FrontPoint, martin_moyce, max_front_error, step_density_error, surge_front,
};
use anyhow::{Result, bail};
use serde::Serialize;
use std::time::Instant;

/// Dimensionless end time `T = t·sqrt(2g/a)` of every run: just past the
/// last reference point used (T = 3).
pub const END_T: f64 = 3.2;
/// Reference window `t_min ≤ T ≤ t_max` of the front error.
pub const ERROR_WINDOW: (f64, f64) = (1.0, 3.0);
/// A front error above this (relative) counts as a blown-up run.
pub const BLOWUP_ERROR: f64 = 0.5;
/// Solver steps between front samples.
const SAMPLE_EVERY: u64 = 10;
/// Gravity of the dam-break scenes (m/s²).
const G: f64 = 9.81;

/// A built-in dam-break scene with `--set` overrides.
#[derive(Clone, Debug, Serialize)]
pub struct Case {
    /// Built-in scene name (`dam_break_2d` or `dam_break_3d`).
    pub scene: String,
    /// Overrides, each `key=value`.
    pub overrides: Vec<String>,
}

impl Case {
    /// A case of `scene` with `overrides`.
    pub fn new(scene: &str, overrides: &[String]) -> Self {
        Self {
            scene: scene.to_owned(),
            overrides: overrides.to_vec(),
        }
    }

    /// The `sphaptic-server simulate` command line that reruns this case to
    /// `end` simulated seconds.
    pub fn command(&self, end: f64) -> String {
        let mut cmd = format!(
            "sphaptic-server simulate {} --end {end:.4} --frame-rate 0",
            self.scene
        );
        for o in &self.overrides {
            cmd.push_str(" --set ");
            cmd.push_str(o);
        }
        cmd
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Status {
    /// Reached `END_T` with every particle inside and a finite front error.
    Ok,
    /// The world's divergence guard stopped it (`sim/guard.rs`: state not
    /// finite, a particle faster than the sound speed, the step collapsing
    /// below `solver.dt_min`).
    Diverged,
    /// Particles left the tank (below the floor or through a side wall).
    Escaped,
    /// The front error exceeded [`BLOWUP_ERROR`].
    Blowup,
    /// The wall-clock budget ran out before `END_T`.
    OverBudget,
}

impl Status {
    /// Short word for the report.
    pub fn word(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Diverged => "diverged",
            Status::Escaped => "leak",
            Status::Blowup => "blowup",
            Status::OverBudget => "over budget",
        }
    }
}

/// What one dam-break run measured.
#[derive(Clone, Debug, Serialize)]
pub struct Run {
    /// The case that was run.
    pub case: Case,
    /// Spatial dimension.
    pub dimension: usize,
    /// Column width over the fluid spacing, `a/Δx`.
    pub a_over_dx: f64,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Boundary particles.
    pub boundary_particles: usize,
    /// Solver steps taken.
    pub steps: u64,
    /// Simulated seconds reached.
    pub sim_seconds: f64,
    /// Simulated seconds of a complete run (`T = END_T`).
    pub end_time: f64,
    /// Wall-clock seconds of the stepping loop (scene building excluded).
    pub wall_seconds: f64,
    /// Largest relative front error over `ERROR_WINDOW` (None if the run
    /// did not cover it).
    pub front_error: Option<f64>,
    /// Most particles outside the tank at any sample.
    pub escaped: usize,
    /// How the run ended.
    pub status: Status,
    /// Pressure-solve iterations and density error per step
    /// ([`step_density_error`]), over every step.
    pub solve: SolveSummary,
}

impl Run {
    /// Wall-clock seconds per simulated second.
    pub fn cost(&self) -> f64 {
        self.wall_seconds / self.sim_seconds.max(f64::MIN_POSITIVE)
    }
}

/// `sqrt(2g/a)`: multiplies seconds into the dimensionless time `T`.
fn time_scale(a: f64) -> f64 {
    (2.0 * G / a).sqrt()
}

/// The scene's column width `a` and tank box.
struct Geometry {
    a: f64,
    spacing: f64,
    tank_min: Vec<f64>,
    tank_max: Vec<f64>,
}

fn geometry(loaded: &LoadedScene) -> Result<Geometry> {
    let scene = &loaded.scene;
    let Some(fluid) = &scene.fluid else {
        bail!("{}: a dam break needs a [fluid]", loaded.origin);
    };
    let Some(block) = fluid.blocks.first() else {
        bail!("{}: a dam break needs a fluid block", loaded.origin);
    };
    let Some(WallShape::Box { min, max, .. }) = scene.walls.first().map(|w| &w.shape) else {
        bail!("{}: a dam break needs a box tank as wall 0", loaded.origin);
    };
    Ok(Geometry {
        a: block.max[0] - block.min[0],
        spacing: fluid.spacing,
        tank_min: min.iter().map(|&v| v as f64).collect(),
        tank_max: max.iter().map(|&v| v as f64).collect(),
    })
}

/// Runs `case` to `T = END_T` (or until it fails, or after
/// `budget_seconds` of wall clock) and measures the front error over
/// `ERROR_WINDOW` as in `tests/tests/physics_dam_break.rs`.
pub fn measure(case: &Case, budget_seconds: f64) -> Result<Run> {
    let loaded = scene::builtin(&case.scene, &case.overrides)?;
    match loaded.scene.dimension {
        2 => run::<2>(case, &loaded, budget_seconds),
        3 => run::<3>(case, &loaded, budget_seconds),
        d => bail!("{}: dimension {d} is not a dam break", loaded.origin),
    }
}

/// Particles outside the tank: beyond a side wall or below the floor (the
/// open top, axis `D−1` upwards, does not count).
fn escaped<const D: usize>(world: &World<D>, g: &Geometry) -> usize {
    let Some(sph) = &world.fluid else { return 0 };
    sph.particles
        .positions
        .iter()
        .filter(|p| {
            (0..D).any(|k| {
                let x = p[k] as f64;
                x < g.tank_min[k] || (k + 1 < D && x > g.tank_max[k])
            })
        })
        .count()
}

fn run<const D: usize>(case: &Case, loaded: &LoadedScene, budget_seconds: f64) -> Result<Run>
where
    Dim<D>: scene::Dimension<D>,
{
    let g = geometry(loaded)?;
    let mut world = scene::build_world::<D>(loaded)?;
    let t_scale = time_scale(g.a);
    let floor = g.tank_min[D - 1];
    let band = 4.0 * g.spacing;
    let mut series = Vec::new();
    let mut most_escaped = 0;
    let mut status = Status::Ok;
    let rho0 = loaded.scene.fluid.as_ref().map_or(1000.0, |f| f.density);
    let mut tally = PressureSolveTally::default();
    let start = Instant::now();
    while world.time * t_scale < END_T {
        world.step();
        if world.diverged().is_some() {
            status = Status::Diverged;
            break;
        }
        if let Some(fluid) = &world.fluid {
            tally.add(&step_density_error(fluid, rho0));
        }
        if !world.steps.is_multiple_of(SAMPLE_EVERY) {
            continue;
        }
        series.push(FrontPoint {
            t: world.time * t_scale,
            z: surge_front(&world, g.tank_min[0], floor, band) / g.a,
        });
        most_escaped = most_escaped.max(escaped(&world, &g));
        if start.elapsed().as_secs_f64() > budget_seconds {
            status = Status::OverBudget;
            break;
        }
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    let front_error = match status {
        Status::Diverged => None,
        _ => max_front_error(&series, &martin_moyce(), ERROR_WINDOW.0, ERROR_WINDOW.1),
    };
    if status == Status::Ok {
        if most_escaped > 0 {
            status = Status::Escaped;
        } else if front_error.is_none_or(|e| e.is_nan() || e > BLOWUP_ERROR) {
            status = Status::Blowup;
        }
    }
    Ok(Run {
        case: case.clone(),
        dimension: D,
        a_over_dx: g.a / g.spacing,
        fluid_particles: world.fluid_particle_count(),
        boundary_particles: world.boundary_particle_count(),
        steps: world.steps,
        sim_seconds: world.time,
        end_time: END_T / t_scale,
        wall_seconds,
        front_error,
        escaped: most_escaped,
        status,
        solve: SolveSummary::of(&tally),
    })
}
