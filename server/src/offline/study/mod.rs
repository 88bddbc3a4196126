//! `study`: what accuracy costs in time (issue 6, part 1).
//!
//! Runs the sweeps on this machine and writes `README.md` (Markdown tables,
//! every row with the command that reruns it), `study.json` (every number)
//! and PNG plots of error against wall-clock seconds per simulated second
//! into the output directory:
//!
//! - [`sweeps::resolution`]: the 2D and 3D dam break at several spacings,
//!   boundary particles and compliant walls, front error against Martin &
//!   Moyce (1952);
//! - [`sweeps::cfl`]: the CFL factor swept upwards until the run fails;
//! - [`sweeps::physics`]: artificial viscosity α (eq. 7) and `h/Δx`
//!   against the dam-break front, and [`poiseuille::sweep`]: α against
//!   the Poiseuille profile;
//! - [`body::sweep`]: deformable-body subdivision against deformation error
//!   (relative to the finest level);
//! - [`haptics::rates`]: force error of the proxy when the contact model
//!   arrives at 50 Hz … 1 kHz, and [`crate::offline::calibrate`] for a
//!   real-time factor of 1 of each method's haptic scene (`haptic_wcsph`
//!   under WCSPH, `haptic_default` under DFSPH);
//! - [`methods::compare`]: WCSPH against DFSPH at matched resolutions
//!   (dam-break front, hydrostatic pressure, density error, held-probe
//!   buoyancy, cost, iterations per step).

pub mod body;
pub mod dam_break;
pub mod haptics;
pub mod methods;
pub mod plot;
pub mod poiseuille;
mod report;
pub mod sweeps;

use crate::offline::calibrate::{self, CalibrateOptions, Calibration};
use crate::scene;
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// What `study` runs and where it writes.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// Small runs only (a few minutes in all) instead of the full sweeps
    /// (up to an hour).
    pub quick: bool,
    /// Output directory (created if missing).
    pub out: PathBuf,
}

/// Every result of a study run (`study.json`).
#[derive(Clone, Debug, Serialize)]
pub struct StudyResults {
    /// Whether this was a `--quick` run.
    pub quick: bool,
    /// Threads the solver used (rayon's pool).
    pub threads: usize,
    /// Wall-clock seconds the whole study took.
    pub wall_seconds: f64,
    /// Resolution sweep.
    pub resolution: Vec<sweeps::Point>,
    /// CFL sweep.
    pub cfl: Vec<sweeps::Point>,
    /// α and h/Δx sweeps.
    pub physics: Vec<sweeps::Point>,
    /// α against the Poiseuille profile.
    pub poiseuille: Vec<poiseuille::PoiseuilleRun>,
    /// Body subdivision levels.
    pub body: Vec<body::BodyRun>,
    /// Haptic update rates.
    pub haptics: haptics::HapticsStudy,
    /// Finest spacing at real-time factor ≥ 1 of each method's haptic
    /// scene ([`CALIBRATED`]).
    pub calibrations: Vec<Calibration>,
    /// WCSPH against DFSPH.
    pub methods: methods::MethodComparison,
}

/// The scene [`crate::offline::calibrate`] searches for each method: the
/// haptic scene made for it.
pub const CALIBRATED: [(&str, &str); 2] = [("haptic_wcsph", "wcsph"), ("haptic_default", "dfsph")];

/// File names of the plots in the output directory.
pub const PLOTS: [&str; 7] = [
    "resolution.png",
    "cfl.png",
    "physics.png",
    "poiseuille.png",
    "body.png",
    "haptics.png",
    "methods.png",
];

/// α of the Poiseuille sweep (a run lasts `∝ 1/α` simulated seconds); the
/// quick study runs only the scene's 0.1.
const POISEUILLE_ALPHAS: [f64; 4] = [0.01, 0.02, 0.05, 0.1];
const QUICK_POISEUILLE_ALPHAS: [f64; 1] = [0.1];
/// Subdivision levels and simulated seconds of the body sweep.
const BODY_LEVELS: ([u32; 5], f64) = ([0, 1, 2, 3, 4], 0.3);
const QUICK_BODY_LEVELS: ([u32; 2], f64) = ([0, 1], 0.15);

/// Wall-clock budget of one dam-break run (s): a run over it is stopped and
/// reported as over budget.
fn budget(quick: bool) -> f64 {
    if quick { 60.0 } else { 900.0 }
}

/// Runs the study and writes `README.md`, `study.json` and [`PLOTS`] into
/// `options.out`.
pub fn run(options: &StudyOptions) -> Result<StudyResults> {
    std::fs::create_dir_all(&options.out)
        .with_context(|| format!("cannot create {}", options.out.display()))?;
    let start = Instant::now();
    let size = sweeps::Size {
        quick: options.quick,
        budget_seconds: budget(options.quick),
    };
    let resolution = sweeps::resolution(size)?;
    let cfl = sweeps::cfl(size)?;
    let physics = sweeps::physics(size)?;
    let (poiseuille, body) = if options.quick {
        (
            poiseuille::sweep(&QUICK_POISEUILLE_ALPHAS)?,
            body::sweep(&QUICK_BODY_LEVELS.0, QUICK_BODY_LEVELS.1)?,
        )
    } else {
        (
            poiseuille::sweep(&POISEUILLE_ALPHAS)?,
            body::sweep(&BODY_LEVELS.0, BODY_LEVELS.1)?,
        )
    };
    let rates: &[f64] = if options.quick {
        &haptics::QUICK_RATES
    } else {
        &haptics::RATES
    };
    let haptics = haptics::rates(&[], rates)?;
    let search = CalibrateOptions {
        seconds: if options.quick { 0.5 } else { 2.5 },
        max_trials: if options.quick { 5 } else { 8 },
        ..CalibrateOptions::default()
    };
    let mut calibrations = Vec::new();
    for (name, method) in CALIBRATED {
        calibrations.extend(calibrate::per_method(
            &scene::builtin(name, &[])?,
            &[],
            &[method.to_owned()],
            &search,
        )?);
    }
    let methods = methods::compare(size)?;
    let results = StudyResults {
        quick: options.quick,
        threads: rayon::current_num_threads(),
        wall_seconds: start.elapsed().as_secs_f64(),
        resolution,
        cfl,
        physics,
        poiseuille,
        body,
        haptics,
        calibrations,
        methods,
    };
    report::plots(&results, &options.out)?;
    std::fs::write(options.out.join("README.md"), report::markdown(&results))?;
    std::fs::write(
        options.out.join("study.json"),
        serde_json::to_string_pretty(&results)?,
    )?;
    Ok(results)
}
