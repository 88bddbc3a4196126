//! Offline runs: `simulate` steps a scene as fast as it can, writes a
//! ParaView series off the solver thread, the wall loads (`walls.csv`) and,
//! when the scene asks, flow profiles (`profile_*.csv`) per frame, and a
//! `summary.json` that scripts and studies read; `bench` measures the
//! solver's throughput; `compare` runs the wall-model comparison.

pub mod bench;
pub mod calibrate;
pub mod compare;
pub mod effects;
pub mod profiles;
pub mod study;
pub mod wall_log;

use crate::recording::{RateWindow, Recorder};
use crate::scene::AnyWorld;
use crate::sim::fluid::PressureSolveTally;
use crate::sim::snapshot::Snapshot;
use crate::sim::world::World;
use anyhow::{Result, bail};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// What an offline run does.
#[derive(Clone, Debug)]
pub struct SimulateOptions {
    /// Simulated seconds to run (s).
    pub end_time: f64,
    /// Frames per simulated second (Hz); 0 writes only the first and last.
    pub frame_rate: f64,
    /// Output directory.
    pub out_dir: PathBuf,
    /// Series name (`<name>.pvd`).
    pub name: String,
    /// Flow profiles to write as CSV at every frame (`[output.profiles]`).
    pub profiles: Option<profiles::ProfileSpec>,
}

/// `summary.json`: what a run did and what it cost.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Scene name.
    pub scene: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Boundary particles.
    pub boundary_particles: usize,
    /// Volume the fluid particles hold at the start, `N Δx^D` (m³; m² in
    /// 2D), 0 without fluid.
    pub fluid_volume: f64,
    /// Volume of the scene's fluid blocks (m³; m² in 2D): less fluid than
    /// this was built where walls or bodies carved the blocks.
    pub block_volume: f64,
    /// Active effects.
    pub effects: Vec<String>,
    /// Solver steps.
    pub steps: u64,
    /// Simulated seconds.
    pub sim_seconds: f64,
    /// Wall-clock seconds of the stepping loop.
    pub wall_seconds: f64,
    /// Fluid particle-steps per wall-clock second.
    pub particle_steps_per_second: f64,
    /// Frames written / dropped because the writer fell behind.
    pub frames_written: u64,
    /// Frames dropped because the writer fell behind.
    pub frames_dropped: u64,
    /// Wall-clock seconds per solver stage.
    pub stage_seconds: std::collections::BTreeMap<String, f64>,
    /// Force of the fluid on each wall at the end (N; N/m in 2D).
    pub wall_forces: std::collections::BTreeMap<String, Vec<f64>>,
    /// The fluid's time integration (`wcsph`, `dfsph`), if there is fluid.
    pub fluid_method: Option<String>,
    /// What the implicit method's pressure solve did per step (absent for
    /// WCSPH).
    pub pressure_solve: Option<PressureSolveSummary>,
    /// Largest excess of the energy over its start and the work put in,
    /// `(E − E(0) − W) / scale`, over the run (the divergence guard's
    /// energy account, `sim/guard.rs`; it stops a run above
    /// `ENERGY_TOLERANCE`).
    pub energy_excess_peak: f64,
}

/// The pressure solve over a run: iterations per step and density error.
#[derive(Clone, Debug, Serialize)]
pub struct PressureSolveSummary {
    /// Divergence-free iterations per step, on average.
    pub divergence_iterations_per_step: f64,
    /// Constant-density iterations per step, on average.
    pub density_iterations_per_step: f64,
    /// Mean compression `max(ρ/ρ0 − 1, 0)` after a step, averaged over steps.
    pub mean_density_error: f64,
    /// Largest compression `ρ/ρ0 − 1` after any step.
    pub max_density_error: f64,
}

impl From<&PressureSolveTally> for PressureSolveSummary {
    fn from(t: &PressureSolveTally) -> Self {
        let steps = t.steps.max(1) as f64;
        Self {
            divergence_iterations_per_step: t.divergence_iterations as f64 / steps,
            density_iterations_per_step: t.density_iterations as f64 / steps,
            mean_density_error: t.mean_density_error(),
            max_density_error: t.max_density_error,
        }
    }
}

impl Summary {
    /// One line for the terminal.
    pub fn describe(&self) -> String {
        format!(
            "{}: {}D, {} fluid + {} boundary particles, fluid volume {:.4e} of the blocks' {:.4e} m{}, {} steps, {:.3} s simulated in {:.2} s ({:.3e} particle-steps/s), {} frames written, {} dropped, peak energy excess {:.3e} of the scale",
            self.scene,
            self.dimension,
            self.fluid_particles,
            self.boundary_particles,
            self.fluid_volume,
            self.block_volume,
            if self.dimension == 2 { "²" } else { "³" },
            self.steps,
            self.sim_seconds,
            self.wall_seconds,
            self.particle_steps_per_second,
            self.frames_written,
            self.frames_dropped,
            self.energy_excess_peak
        )
    }
}

/// Runs a world to `end_time`, writing frames and `summary.json` into
/// `out_dir`.
pub fn simulate(world: AnyWorld, options: &SimulateOptions) -> Result<Summary> {
    if !(options.end_time.is_finite() && options.end_time > 0.0) {
        bail!(
            "--end must be a positive number of seconds, got {}",
            options.end_time
        );
    }
    if !(options.frame_rate.is_finite() && options.frame_rate >= 0.0) {
        bail!("--frame-rate must be ≥ 0, got {}", options.frame_rate);
    }
    match world {
        AnyWorld::Two(w) => run(w, options),
        AnyWorld::Three(w) => run(w, options),
    }
}

/// Progress: a bar on a terminal, plain lines every 10 % otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    next_line: f64,
    end: f64,
}

impl Progress {
    fn new(end: f64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(1000);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {msg} [{elapsed_precise} < {eta}]",
                )
                .expect("static template"),
            );
            bar
        });
        Self {
            bar,
            next_line: 0.1,
            end,
        }
    }

    fn update(&mut self, t: f64, steps: u64) {
        let f = (t / self.end).min(1.0);
        match &self.bar {
            Some(bar) => {
                bar.set_position((f * 1000.0) as u64);
                bar.set_message(format!("t = {t:.4} s, {steps} steps"));
            }
            None if f >= self.next_line => {
                log::info!(
                    "progress: {:>3.0} %  t = {t:.4} s  {steps} steps",
                    f * 100.0
                );
                self.next_line += 0.1;
            }
            None => {}
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

fn run<const D: usize>(mut world: World<D>, options: &SimulateOptions) -> Result<Summary> {
    let (fluid_volume, block_volume) = world.fluid.as_ref().map_or((0.0, 0.0), |f| {
        (f64::from(f.volume()), f64::from(f.block_volume))
    });
    let mut snapshot = Snapshot::default();
    world.snapshot(&mut snapshot);
    let mut frames = Recorder::create(
        &options.out_dir,
        &options.name,
        world.snapshot_layout(),
        &snapshot,
        world.boundary_snapshot(),
    )?;
    let start = Instant::now();
    let mut rates = RateWindow::new(0.0, world.time, world.steps);
    let mut offer = |world: &World<D>, frames: &mut Recorder| {
        world.snapshot(&mut snapshot);
        let stats = rates.advance(start.elapsed().as_secs_f64(), world.time, world.steps);
        frames.offer(&snapshot, &stats);
    };
    let frame_interval = if options.frame_rate > 0.0 {
        1.0 / options.frame_rate
    } else {
        f64::INFINITY
    };
    offer(&world, &mut frames);
    let mut profile_csv = match &options.profiles {
        Some(spec) => {
            let sampler = spec.sampler::<D>()?;
            let mut writer = profiles::ProfileWriter::create(&options.out_dir, sampler)?;
            writer.record(&world)?;
            Some(writer)
        }
        None => None,
    };
    let mut walls_csv = wall_log::WallLog::create(&options.out_dir, &world)?;
    let mut next_frame = frame_interval;
    let mut progress = Progress::new(options.end_time);
    let start_steps = world.steps;
    let mut solves = PressureSolveTally::default();
    while world.time < options.end_time {
        let dt = match world.step_checked() {
            Ok(dt) => dt,
            Err(d) => {
                // Keep what was written up to the divergence.
                offer(&world, &mut frames);
                frames.finish()?;
                return Err(d.into());
            }
        };
        if let Some(s) = world
            .fluid
            .as_ref()
            .and_then(|f| f.method.get().pressure_solve())
        {
            solves.add(&s);
        }
        if let Some(log) = &mut walls_csv {
            log.accumulate(&world, dt);
        }
        let frame_due = world.time + 1e-12 >= next_frame;
        if frame_due {
            offer(&world, &mut frames);
            next_frame += frame_interval;
        }
        // The CSV series get a row per frame and one at the end.
        if frame_due || world.time >= options.end_time {
            if let Some(p) = &mut profile_csv {
                p.record(&world)?;
            }
            if let Some(log) = &mut walls_csv {
                log.record(world.time)?;
            }
        }
        if world.steps.is_multiple_of(64) {
            progress.update(world.time, world.steps);
        }
    }
    let wall = start.elapsed().as_secs_f64();
    progress.finish();
    if frame_interval.is_infinite() {
        offer(&world, &mut frames);
    }
    let (written, dropped) = frames.finish()?;
    if let Some(p) = profile_csv {
        p.finish()?;
    }
    if let Some(log) = walls_csv {
        log.finish()?;
    }
    let steps = world.steps - start_steps;
    let summary = Summary {
        scene: options.name.clone(),
        dimension: D,
        fluid_particles: world.fluid_particle_count(),
        boundary_particles: world.boundary_particle_count(),
        fluid_volume,
        block_volume,
        effects: world
            .active_effects()
            .iter()
            .map(|s| s.to_string())
            .collect(),
        steps,
        sim_seconds: world.time,
        wall_seconds: wall,
        particle_steps_per_second: world.fluid_particle_count() as f64 * steps as f64 / wall,
        frames_written: written,
        frames_dropped: dropped,
        stage_seconds: world
            .timers
            .report()
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect(),
        wall_forces: world
            .wall_names
            .iter()
            .zip(&world.wall_forces)
            .map(|(n, f)| (n.clone(), f.iter().map(|&x| x as f64).collect()))
            .collect(),
        fluid_method: world
            .fluid
            .as_ref()
            .map(|f| f.method.get().name().to_string()),
        pressure_solve: (solves.steps > 0).then(|| PressureSolveSummary::from(&solves)),
        energy_excess_peak: world.energy_account().map_or(0.0, |a| a.peak_excess),
    };
    std::fs::write(
        options.out_dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    Ok(summary)
}
