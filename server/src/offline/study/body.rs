//! Deformable body: icosphere subdivision level against deformation error
//! (relative to the finest level) and cost, on `server/scenes/floating_ball.toml`
//! (a light ball splashing into a tank, two-way coupled).
//!
//! The deformation is the ball's vertical strain `ε(t) = e_z(t)/e_z(0) − 1`
//! (`e_z` the vertical extent of its vertices), a measure every level
//! shares; the error of a level is `max_t |ε(t) − ε_finest(t)|` over common
//! sample times, reported also relative to `max_t |ε_finest|`.

use super::dam_break::Case;
use crate::scene;
use crate::sim::world::World;
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::time::Instant;

/// The scene.
pub const SCENE: &str = "floating_ball";
/// Simulated time between strain samples (s).
const SAMPLE_INTERVAL: f64 = 0.005;

/// One subdivision level.
#[derive(Clone, Debug, Serialize)]
pub struct BodyRun {
    /// The case (scene and overrides).
    pub case: Case,
    /// Icosphere subdivision level.
    pub subdivision: u32,
    /// Body vertices.
    pub vertices: usize,
    /// Solver steps.
    pub steps: u64,
    /// Simulated seconds.
    pub sim_seconds: f64,
    /// Wall-clock seconds of the stepping loop.
    pub wall_seconds: f64,
    /// Largest vertical strain `|ε|` over the run.
    pub max_strain: f64,
    /// Centroid height at the end (m).
    pub final_centroid_z: f64,
    /// `max_t |ε − ε_finest|` (filled in after the finest level ran).
    pub strain_error: f64,
    /// `strain_error / max_t |ε_finest|`.
    pub relative_error: f64,
    /// `max_t |z_c − z_c,finest|` of the centroid height (m).
    pub centroid_error: f64,
}

impl BodyRun {
    /// Wall-clock seconds per simulated second.
    pub fn cost(&self) -> f64 {
        self.wall_seconds / self.sim_seconds.max(f64::MIN_POSITIVE)
    }
}

/// Vertical extent of body 0's vertices (m).
fn vertical_extent(world: &World<3>) -> f64 {
    let (lo, hi) = world.bodies[0]
        .body
        .positions()
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.z as f64), hi.max(p.z as f64))
        });
    hi - lo
}

/// Strain and centroid height series of one level, sampled every
/// [`SAMPLE_INTERVAL`].
struct Series {
    run: BodyRun,
    strain: Vec<f64>,
    centroid: Vec<f64>,
}

fn run(subdivision: u32, end: f64) -> Result<Series> {
    let case = Case::new(SCENE, &[format!("bodies.0.subdivision={subdivision}")]);
    let loaded = scene::builtin(SCENE, &case.overrides)?;
    let mut world = scene::build_world::<3>(&loaded)?;
    if world.bodies.is_empty() {
        bail!("{SCENE} has no body");
    }
    let rest = vertical_extent(&world);
    let (mut strain, mut centroid) = (Vec::new(), Vec::new());
    let mut next = 0.0;
    let start = Instant::now();
    while world.time < end {
        if world.time >= next {
            strain.push(vertical_extent(&world) / rest - 1.0);
            centroid.push(world.bodies[0].body.centroid().z);
            next += SAMPLE_INTERVAL;
        }
        world
            .step_checked()
            .with_context(|| format!("{SCENE} at subdivision {subdivision}"))?;
        if !world.time.is_finite() || !strain.last().is_some_and(|s| s.is_finite()) {
            bail!("{SCENE} at subdivision {subdivision}: the run became NaN");
        }
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    log::info!("body subdivision {subdivision}: {wall_seconds:.1} wall s");
    Ok(Series {
        run: BodyRun {
            case,
            subdivision,
            vertices: world.bodies[0].body.positions().len(),
            steps: world.steps,
            sim_seconds: world.time,
            wall_seconds,
            max_strain: strain.iter().fold(0.0, |m, s| m.max(s.abs())),
            final_centroid_z: world.bodies[0].body.centroid().z,
            strain_error: 0.0,
            relative_error: 0.0,
            centroid_error: 0.0,
        },
        strain,
        centroid,
    })
}

/// Largest `|a_i − b_i|` over the common samples.
fn max_difference(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Runs `floating_ball` for `end` simulated seconds at each level of
/// `levels` (increasing; the last is the finest, the reference).
pub fn sweep(levels: &[u32], end: f64) -> Result<Vec<BodyRun>> {
    let series: Vec<Series> = levels.iter().map(|&l| run(l, end)).collect::<Result<_>>()?;
    let Some(finest) = series.last() else {
        return Ok(Vec::new());
    };
    let scale = finest.run.max_strain.max(f64::MIN_POSITIVE);
    Ok(series
        .iter()
        .map(|s| {
            let strain_error = max_difference(&s.strain, &finest.strain);
            BodyRun {
                strain_error,
                relative_error: strain_error / scale,
                centroid_error: max_difference(&s.centroid, &finest.centroid),
                ..s.run.clone()
            }
        })
        .collect())
}
