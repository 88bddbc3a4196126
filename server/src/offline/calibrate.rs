//! `calibrate`: the finest fluid spacing of a scene that still runs at a
//! real-time factor (simulated seconds per wall-clock second) of at least
//! a target on this machine.
//!
//! The cost of a simulated second scales as `Δx^−(D+1)` (particles `∝
//! Δx^−D`, time step `∝ h ∝ Δx`), so from each measured trial the spacing
//! that would hit the target is predicted with that power law; once one
//! spacing passes and a finer one fails, the search bisects between them
//! (geometrically) until they are within the tolerance.
//!
//! [`per_method`] runs the search once per fluid method (`solver.method`),
//! every other key of the scene kept: the finest real-time spacing of the
//! paper's WCSPH, whose step is bounded by the sound speed, and of DFSPH,
//! whose step is bounded by the flow speed.

use crate::scene::{self, AnyWorld, LoadedScene, SceneError};
use crate::sim::fluid::MethodKind;
use crate::sim::guard::Divergence;
use crate::sim::world::World;
use serde::Serialize;
use std::time::Instant;

/// How the search runs.
#[derive(Clone, Copy, Debug)]
pub struct CalibrateOptions {
    /// Real-time factor the chosen spacing must hold. Default 1.
    pub target_rtf: f64,
    /// Wall-clock seconds of stepping per trial (s). Default 2.5.
    pub seconds: f64,
    /// Most spacings tried. Default 8.
    pub max_trials: usize,
    /// The search stops when the finest passing spacing is within this
    /// relative distance of the coarsest failing one finer than it.
    /// Default 0.05.
    pub tolerance: f64,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        Self {
            target_rtf: 1.0,
            seconds: 2.5,
            max_trials: 8,
            tolerance: 0.05,
        }
    }
}

/// Finer spacings than the one that gives this many fluid particles are not
/// tried (memory and build time).
pub const MAX_PARTICLES: f64 = 4.0e6;

/// Solver steps taken before the clock starts (first allocations, thread
/// pool start-up).
const WARMUP_STEPS: u64 = 3;

/// One measured spacing.
#[derive(Clone, Debug, Serialize)]
pub struct Trial {
    /// Fluid spacing `Δx` (m).
    pub spacing: f64,
    /// Fluid particles at that spacing.
    pub fluid_particles: usize,
    /// Solver steps timed.
    pub steps: u64,
    /// Simulated seconds of the timed steps.
    pub sim_seconds: f64,
    /// Wall-clock seconds of the timed steps.
    pub wall_seconds: f64,
    /// Real-time factor `sim_seconds / wall_seconds`.
    pub rtf: f64,
}

/// The search's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct Calibration {
    /// Where the scene came from (`builtin:<name>` or a path).
    pub scene: String,
    /// The fluid method the trials ran (`solver.method`).
    pub method: String,
    /// The overrides every trial used besides `fluid.spacing`.
    pub overrides: Vec<String>,
    /// The real-time factor asked for.
    pub target_rtf: f64,
    /// Wall-clock seconds of stepping per trial (s).
    pub seconds_per_trial: f64,
    /// Every trial, in the order run.
    pub trials: Vec<Trial>,
    /// Index into `trials` of the finest spacing that held the target.
    pub chosen: Option<usize>,
}

impl Calibration {
    /// The finest trial that held the target, if any did.
    pub fn chosen_trial(&self) -> Option<&Trial> {
        self.chosen.map(|i| &self.trials[i])
    }

    /// Markdown table of the trials (finest first) with the chosen one
    /// marked, followed by the verdict.
    pub fn table(&self) -> String {
        let mut order: Vec<usize> = (0..self.trials.len()).collect();
        order.sort_by(|&a, &b| self.trials[a].spacing.total_cmp(&self.trials[b].spacing));
        let mut s = String::from(
            "| fluid.spacing (m) | fluid particles | steps | sim s | wall s | real-time factor | |\n|---:|---:|---:|---:|---:|---:|---|\n",
        );
        for i in order {
            let t = &self.trials[i];
            s.push_str(&format!(
                "| {:.5} | {} | {} | {:.3} | {:.2} | {:.3} | {} |\n",
                t.spacing,
                t.fluid_particles,
                t.steps,
                t.sim_seconds,
                t.wall_seconds,
                t.rtf,
                if Some(i) == self.chosen {
                    "**chosen**"
                } else {
                    ""
                }
            ));
        }
        match self.chosen_trial() {
            Some(t) => s.push_str(&format!(
                "\nFinest spacing holding a real-time factor ≥ {} with {}: `--set fluid.spacing={:.5}` ({} fluid particles, RTF {:.2}).\n",
                self.target_rtf, self.method, t.spacing, t.fluid_particles, t.rtf
            )),
            None => s.push_str(&format!(
                "\nNo spacing tried held a real-time factor ≥ {} with {}.\n",
                self.target_rtf, self.method
            )),
        }
        s
    }
}

/// Why a calibration could not run.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// The scene has no `[fluid]`, so there is no spacing to search.
    #[error("{0}: the scene has no [fluid]; calibrate searches fluid.spacing")]
    NoFluid(String),
    /// The target or the trial time is not a positive finite number.
    #[error("--target-rtf and --seconds must be positive, got {target_rtf} and {seconds}")]
    BadOptions {
        /// The target asked for.
        target_rtf: f64,
        /// Seconds per trial asked for.
        seconds: f64,
    },
    /// The scene with a trial spacing did not load or build.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A trial diverged: its timing would mean nothing.
    #[error("at fluid.spacing = {spacing} m: {source}")]
    Diverged {
        /// The trial's spacing (m).
        spacing: f64,
        /// What the divergence guard found.
        source: Divergence,
    },
}

/// Searches `fluid.spacing` of `base` (loaded with `overrides`, which every
/// trial keeps) for the finest spacing whose real-time factor is at least
/// `options.target_rtf`, printing one line per trial on stderr.
pub fn calibrate(
    base: &LoadedScene,
    overrides: &[String],
    options: &CalibrateOptions,
) -> Result<Calibration, CalibrateError> {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(options.target_rtf) || !positive(options.seconds) {
        return Err(CalibrateError::BadOptions {
            target_rtf: options.target_rtf,
            seconds: options.seconds,
        });
    }
    let Some(fluid) = &base.scene.fluid else {
        return Err(CalibrateError::NoFluid(base.origin.clone()));
    };
    let exponent = 1.0 / (base.scene.dimension as f64 + 1.0);
    let mut result = Calibration {
        scene: base.origin.clone(),
        method: method_name(base.scene.solver.method).to_owned(),
        overrides: overrides.to_vec(),
        target_rtf: options.target_rtf,
        seconds_per_trial: options.seconds,
        trials: Vec::new(),
        chosen: None,
    };
    let mut spacing = fluid.spacing;
    let mut finest_allowed = 0.0;
    for _ in 0..options.max_trials {
        let trial = measure(base, overrides, spacing, options.seconds)?;
        log::info!(
            "{}, fluid.spacing={:.5}: {} particles, real-time factor {:.3}",
            result.method,
            trial.spacing,
            trial.fluid_particles,
            trial.rtf
        );
        if result.trials.is_empty() {
            finest_allowed = spacing
                * (trial.fluid_particles as f64 / MAX_PARTICLES)
                    .powf(1.0 / base.scene.dimension as f64);
        }
        let predicted = spacing * (options.target_rtf / trial.rtf.max(1e-9)).powf(exponent);
        result.trials.push(trial);
        result.chosen = finest_passing(&result.trials, options.target_rtf);
        let pass = result.chosen_trial().map(|t| t.spacing);
        let fail = pass.and_then(|p| {
            result
                .trials
                .iter()
                .filter(|t| t.rtf < options.target_rtf && t.spacing < p)
                .map(|t| t.spacing)
                .reduce(f64::max)
        });
        let next = match (pass, fail) {
            (Some(p), Some(f)) => (p * f).sqrt(),
            (Some(p), None) => predicted
                .clamp(spacing / 2.0, spacing * 2.0)
                .min(p / (1.0 + options.tolerance)),
            // Nothing passed yet: coarser by at least the tolerance, so a
            // near miss does not end the search as a repeat.
            (None, _) => predicted.clamp(spacing * (1.0 + options.tolerance), spacing * 2.0),
        }
        .max(finest_allowed);
        let converged = match (pass, fail) {
            (Some(p), Some(f)) => p / f < 1.0 + options.tolerance,
            _ => false,
        };
        let repeated = result
            .trials
            .iter()
            .any(|t| (t.spacing / next - 1.0).abs() < 0.5 * options.tolerance);
        if converged || repeated {
            break;
        }
        spacing = next;
    }
    Ok(result)
}

/// The `solver.method` name of `kind`.
fn method_name(kind: MethodKind) -> &'static str {
    match kind {
        MethodKind::Wcsph => "wcsph",
        MethodKind::Dfsph => "dfsph",
    }
}

/// [`calibrate`] of `base` (loaded with `overrides`) once per method of
/// `methods` (`solver.method` names), each search with `overrides` and
/// `solver.method` set to it; with no methods, the scene's own.
pub fn per_method(
    base: &LoadedScene,
    overrides: &[String],
    methods: &[String],
    options: &CalibrateOptions,
) -> Result<Vec<Calibration>, CalibrateError> {
    if methods.is_empty() {
        return Ok(vec![calibrate(base, overrides, options)?]);
    }
    methods
        .iter()
        .map(|m| {
            let mut all = overrides.to_vec();
            all.push(format!("solver.method=\"{m}\""));
            let loaded = scene::load_str(&base.source, &base.origin, &all)?;
            calibrate(&loaded, &all, options)
        })
        .collect()
}

/// Index of the smallest spacing with `rtf ≥ target`.
fn finest_passing(trials: &[Trial], target: f64) -> Option<usize> {
    trials
        .iter()
        .enumerate()
        .filter(|(_, t)| t.rtf >= target)
        .min_by(|a, b| a.1.spacing.total_cmp(&b.1.spacing))
        .map(|(i, _)| i)
}

/// Builds `base` with `overrides` and `fluid.spacing = spacing` and times
/// its steps for `seconds` of wall clock.
pub fn measure(
    base: &LoadedScene,
    overrides: &[String],
    spacing: f64,
    seconds: f64,
) -> Result<Trial, CalibrateError> {
    let mut all = overrides.to_vec();
    all.push(format!("fluid.spacing={spacing}"));
    let loaded = scene::load_str(&base.source, &base.origin, &all)?;
    let (steps, sim_seconds, wall_seconds, fluid_particles) = match scene::build(&loaded)? {
        AnyWorld::Two(w) => time_steps(w, seconds),
        AnyWorld::Three(w) => time_steps(w, seconds),
    }
    .map_err(|source| CalibrateError::Diverged { spacing, source })?;
    Ok(Trial {
        spacing,
        fluid_particles,
        steps,
        sim_seconds,
        wall_seconds,
        rtf: sim_seconds / wall_seconds.max(f64::MIN_POSITIVE),
    })
}

/// Steps `world` for at least `seconds` of wall clock after
/// [`WARMUP_STEPS`]; returns (steps, simulated s, wall s, fluid particles),
/// or the divergence that stopped it.
fn time_steps<const D: usize>(
    mut world: World<D>,
    seconds: f64,
) -> Result<(u64, f64, f64, usize), Divergence> {
    for _ in 0..WARMUP_STEPS {
        world.step_checked()?;
    }
    let (t0, n0) = (world.time, world.steps);
    let start = Instant::now();
    loop {
        world.step_checked()?;
        if start.elapsed().as_secs_f64() >= seconds {
            break;
        }
    }
    Ok((
        world.steps - n0,
        world.time - t0,
        start.elapsed().as_secs_f64(),
        world.fluid_particle_count(),
    ))
}
