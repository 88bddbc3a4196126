//! `compare-walls`: the paper's claim measured (issue 3, item 7). The same
//! 2D and 3D dam breaks run with boundary-particle walls and with the
//! paper's compliant polygons, frictionless and with floor friction
//! `μ_k = 0.2` (see `tests/tests/physics_compliant_walls.rs` for why); for
//! each, the particle count (fluid plus boundary), the wall-clock cost per
//! simulated second and the surge-front error against Martin & Moyce
//! (1952), as a Markdown table.

use crate::scene::{self, AnyWorld};
use crate::sim::world::World;
use crate::validation::{FrontPoint, martin_moyce, max_front_error, surge_front};
use anyhow::{Context, Result};
use std::time::Instant;

/// Column width `a` of both dam-break scenes (m).
const COLUMN_WIDTH: f64 = 0.1;

/// Height above the floor within which particles count for the surge
/// front, in fluid spacings.
const FRONT_BAND_SPACINGS: f64 = 4.0;

/// The wall variants compared: a label and the scene overrides selecting it.
pub const VARIANTS: &[(&str, &[&str])] = &[
    ("particles", &["walls.0.model=particles"]),
    ("compliant", &["walls.0.model=compliant"]),
    (
        "compliant, μ_k = 0.2",
        &["walls.0.model=compliant", "walls.0.mu_k=0.2"],
    ),
];

/// What `compare-walls` runs.
#[derive(Clone, Debug)]
pub struct CompareOptions {
    /// Simulated seconds per run; 0.23 s reaches `T = t·sqrt(2g/a) = 3.2`.
    pub end_time: f64,
    /// Fluid spacing of the 2D dam break (m).
    pub spacing_2d: f64,
    /// Fluid spacing of the 3D dam break (m).
    pub spacing_3d: f64,
    /// Extra scene overrides applied to every run (`key=value`).
    pub overrides: Vec<String>,
    /// Runs per case; the fastest wall-clock time is reported, so other
    /// load on the machine inflates the cost less. At least 1.
    pub repeats: usize,
}

/// One run of the comparison.
#[derive(Clone, Debug)]
pub struct CompareRow {
    /// Built-in scene name.
    pub scene: String,
    /// Wall variant (a label of [`VARIANTS`]).
    pub walls: String,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Boundary particles.
    pub boundary_particles: usize,
    /// Solver steps taken.
    pub steps: u64,
    /// Wall-clock seconds per simulated second.
    pub wall_per_sim_second: f64,
    /// Largest relative front error against Martin & Moyce for
    /// `1 ≤ T ≤ min(3, T_end)`; `None` if the run is too short.
    pub front_error: Option<f64>,
}

/// Steps `world` to `end_time`, sampling the surge front every 20 steps;
/// returns the dimensionless front series and the wall-clock seconds spent.
fn run_dam_break<const D: usize>(world: &mut World<D>, end_time: f64) -> (Vec<FrontPoint>, f64) {
    let t_scale = (2.0 * 9.81 / COLUMN_WIDTH).sqrt();
    let band = FRONT_BAND_SPACINGS * world.fluid.as_ref().map_or(0.0, |f| f.spacing as f64);
    let mut series = Vec::new();
    let start = Instant::now();
    while world.time < end_time {
        world.step();
        if world.steps.is_multiple_of(20) {
            series.push(FrontPoint {
                t: world.time * t_scale,
                z: surge_front(world, 0.0, 0.0, band) / COLUMN_WIDTH,
            });
        }
    }
    (series, start.elapsed().as_secs_f64())
}

/// One measured run.
struct Run {
    fluid: usize,
    boundary: usize,
    steps: u64,
    series: Vec<FrontPoint>,
    wall_seconds: f64,
}

/// Runs `world` to `end_time` (see [`run_dam_break`]) and counts it.
fn measure<const D: usize>(mut world: World<D>, end_time: f64) -> Run {
    let (series, wall_seconds) = run_dam_break(&mut world, end_time);
    Run {
        fluid: world.fluid_particle_count(),
        boundary: world.boundary_particle_count(),
        steps: world.steps,
        series,
        wall_seconds,
    }
}

/// Runs one scene with one wall variant `(label, overrides)`.
pub fn compare_one(
    scene_name: &str,
    (label, variant): (&str, &[&str]),
    spacing: f64,
    options: &CompareOptions,
) -> Result<CompareRow> {
    let mut overrides: Vec<String> = variant.iter().map(|s| s.to_string()).collect();
    overrides.push(format!("fluid.spacing={spacing}"));
    overrides.extend(options.overrides.iter().cloned());
    let loaded = scene::builtin(scene_name, &overrides)
        .with_context(|| format!("{scene_name} with {label} walls"))?;
    let mut fastest = f64::INFINITY;
    let mut outcome = None;
    for _ in 0..options.repeats.max(1) {
        let run = match scene::build(&loaded)? {
            AnyWorld::Two(w) => measure(w, options.end_time),
            AnyWorld::Three(w) => measure(w, options.end_time),
        };
        fastest = fastest.min(run.wall_seconds);
        outcome = Some(run);
    }
    let Run {
        fluid,
        boundary,
        steps,
        series,
        ..
    } = outcome.expect("at least one run");
    let t_end = series.last().map_or(0.0, |p| p.t);
    Ok(CompareRow {
        scene: scene_name.to_string(),
        walls: label.to_string(),
        fluid_particles: fluid,
        boundary_particles: boundary,
        steps,
        wall_per_sim_second: fastest / options.end_time,
        front_error: max_front_error(&series, &martin_moyce(), 1.0, t_end.min(3.0)),
    })
}

/// Runs every combination of (2D, 3D) × [`VARIANTS`].
pub fn compare(options: &CompareOptions) -> Result<Vec<CompareRow>> {
    let mut rows = Vec::new();
    for (scene_name, spacing) in [
        ("dam_break_2d", options.spacing_2d),
        ("dam_break_3d", options.spacing_3d),
    ] {
        for &variant in VARIANTS {
            rows.push(compare_one(scene_name, variant, spacing, options)?);
        }
    }
    Ok(rows)
}

/// The rows as a Markdown table.
pub fn markdown(rows: &[CompareRow]) -> String {
    let mut out = String::from(
        "| scene | walls | fluid particles | boundary particles | total particles | steps | wall-clock s per simulated s | front error (1 ≤ T ≤ 3) |\n\
         |---|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let error = r
            .front_error
            .map_or("n/a".to_string(), |e| format!("{:.1} %", 100.0 * e));
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.1} | {} |\n",
            r.scene,
            r.walls,
            r.fluid_particles,
            r.boundary_particles,
            r.fluid_particles + r.boundary_particles,
            r.steps,
            r.wall_per_sim_second,
            error
        ));
    }
    out
}
