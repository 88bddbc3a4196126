//! The solver thread (docs/architecture.md, "Processes and threads"):
//! steps a [`Simulation`], keeps sim time on wall time in real-time mode,
//! applies control commands and hands each probe's contact model to the
//! haptic thread.

use std::sync::atomic::Ordering;

use crossbeam::channel::{Receiver, Sender};
use nalgebra::Vector3;

use crate::haptics::contact::ContactModel;
use crate::runtime::clock::Clock;
use crate::runtime::handoff::Latest;
use crate::runtime::shared::{Counters, ProbeLink};
use crate::runtime::view::FrameTap;
use crate::sim::fluid::{PressureSolve, PressureSolveTally};
use crate::sim::snapshot::{Snapshot, SnapshotLayout};

/// What the solver thread drives. Implemented by the lead for `sim::World`;
/// tests may implement it for fixtures.
pub trait Simulation: Send {
    /// Takes one solver step and returns its dt (s).
    fn step(&mut self) -> f64;
    /// Simulated time (s).
    fn sim_time(&self) -> f64;
    /// Moves probe `probe`'s kinematic body towards the proxy state.
    fn set_probe_target(&mut self, probe: usize, position: Vector3<f64>, velocity: Vector3<f64>);
    /// Parks probe `probe` out of the scene (its client is gone).
    fn release_probe(&mut self, probe: usize);
    /// The local contact model of probe `probe` after the last step.
    fn contact_model(&self, probe: usize) -> ContactModel;
    /// Number of probes the scene has.
    fn max_probes(&self) -> usize;
    /// Restores the initial state.
    fn reset(&mut self);
    /// Sets a scene parameter; `Err` says why it was refused.
    fn set_parameter(&mut self, key: &str, value: &str) -> Result<(), String>;
    /// Number of particles.
    fn particle_count(&self) -> usize;
    /// Names of the active effects, e.g. `["fluid", "gravity", "probe"]`.
    fn active_effects(&self) -> Vec<String>;
    /// Accumulated seconds per stage or effect since start.
    fn stage_seconds(&self) -> Vec<(String, f64)>;
    /// The fluid's time integration (`wcsph`, `dfsph`); empty without fluid.
    fn fluid_method(&self) -> &'static str {
        ""
    }
    /// What the last step's pressure solve did (implicit methods only).
    fn pressure_solve(&self) -> Option<PressureSolve> {
        None
    }
    /// The surfaces a snapshot holds; `None`: the simulation offers no
    /// snapshots (nothing to view or record).
    fn snapshot_layout(&self) -> Option<SnapshotLayout> {
        None
    }
    /// Copies the current state into `out` (see [`World::snapshot`]).
    ///
    /// [`World::snapshot`]: crate::sim::world::World
    fn snapshot(&self, _out: &mut Snapshot) {}
    /// Why the simulation diverged, if it has (see [`World::diverged`]).
    ///
    /// [`World::diverged`]: crate::sim::world::World::diverged
    fn diverged(&self) -> Option<String> {
        None
    }
    /// The boundary particles, positions and wall index (see
    /// [`World::boundary_snapshot`]).
    ///
    /// [`World::boundary_snapshot`]: crate::sim::world::World
    fn boundary_snapshot(&self) -> Option<(Vec<[f32; 3]>, Vec<f32>)> {
        None
    }
}

/// Solver thread settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverConfig {
    /// Track wall time (true, default) or step as fast as possible (false).
    pub realtime: bool,
    /// Largest lag of sim time behind wall time that is caught up (s); more
    /// is dropped and reported as `SOLVER_BEHIND`. Default 0.05 s.
    pub max_lag: f64,
    /// Period of [`SolverReport`]s (s). Default 1 s.
    pub report_period: f64,
    /// Longest sleep between checks for commands and probe targets (s).
    /// Default 1 ms.
    pub max_sleep: f64,
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            realtime: true,
            max_lag: 0.05,
            report_period: 1.0,
            max_sleep: 1e-3,
        }
    }
}

/// A control command the solver thread applies between steps.
#[derive(Debug, Clone, PartialEq)]
pub enum SolverCommand {
    /// [`Simulation::reset`].
    Reset,
    /// Stop advancing sim time.
    Pause,
    /// Resume advancing sim time (re-anchored on the current wall time).
    Resume,
    /// [`Simulation::set_parameter`].
    SetParameter {
        /// Scene key.
        key: String,
        /// New value.
        value: String,
    },
}

/// A command with the channel its outcome goes back on.
#[derive(Debug)]
pub struct ControlJob {
    /// What to do.
    pub command: SolverCommand,
    /// Receives `Ok` or the reason of refusal.
    pub reply: Sender<Result<(), String>>,
}

/// What the solver reports once per [`SolverConfig::report_period`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SolverReport {
    /// [`Simulation::particle_count`].
    pub particle_count: usize,
    /// [`Simulation::active_effects`].
    pub effects: Vec<String>,
    /// [`Simulation::stage_seconds`].
    pub stages: Vec<(String, f64)>,
    /// Steps per wall second over the period (Hz).
    pub solver_rate_hz: f64,
    /// Sim seconds per wall second over the period.
    pub real_time_factor: f64,
    /// Sim time dropped over the period because the solver could not keep up (s).
    pub dropped_sim_time: f64,
    /// [`Simulation::fluid_method`].
    pub fluid_method: &'static str,
    /// Pressure-solve iterations per step over the period (both solves; 0
    /// for WCSPH).
    pub pressure_iterations: f64,
    /// Mean density error after a step, averaged over the period (0 for
    /// WCSPH).
    pub density_error: f64,
}

/// What the real-time pacer says to do next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// Sim time is due: take a step.
    Step,
    /// Sim time is ahead of wall time: wait until this wall time (s).
    WaitUntil(f64),
}

/// Keeps sim time on wall time: sim time `s` is due at wall time
/// `anchor_wall + (s − anchor_sim)`. A lag larger than `max_lag` is not
/// caught up; the excess is dropped (the anchor moves) and accumulated in
/// [`RealTimePacer::dropped`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealTimePacer {
    max_lag: f64,
    anchor_wall: f64,
    anchor_sim: f64,
    dropped: f64,
}

impl RealTimePacer {
    /// A pacer where sim time `sim` is due now (`wall`).
    pub fn new(max_lag: f64, wall: f64, sim: f64) -> Self {
        Self {
            max_lag,
            anchor_wall: wall,
            anchor_sim: sim,
            dropped: 0.0,
        }
    }

    /// Makes sim time `sim` due at wall time `wall` (after a pause or reset).
    pub fn reanchor(&mut self, wall: f64, sim: f64) {
        self.anchor_wall = wall;
        self.anchor_sim = sim;
    }

    /// Decides, at wall time `wall` with sim time `sim`, whether to step.
    pub fn pace(&mut self, wall: f64, sim: f64) -> Pace {
        let lag = self.anchor_sim + (wall - self.anchor_wall) - sim;
        if lag > self.max_lag {
            let excess = lag - self.max_lag;
            self.anchor_sim -= excess;
            self.dropped += excess;
        }
        // Within a nanosecond counts as due (clocks tick in whole nanoseconds).
        if lag >= -1e-9 {
            Pace::Step
        } else {
            Pace::WaitUntil(self.anchor_wall + (sim - self.anchor_sim))
        }
    }

    /// Sim time dropped so far (s).
    pub fn dropped(&self) -> f64 {
        self.dropped
    }
}

/// The solver loop, one iteration per [`SolverLoop::tick`], so tests can
/// drive it on a mock clock.
pub struct SolverLoop<'a> {
    sim: &'a mut dyn Simulation,
    clock: &'a dyn Clock,
    counters: &'a Counters,
    links: &'a [ProbeLink],
    commands: Receiver<ControlJob>,
    reports: &'a Latest<SolverReport>,
    config: SolverConfig,
    pacer: RealTimePacer,
    active: Vec<bool>,
    window: Window,
    /// The view's frames, when a view or recording is on.
    tap: Option<FrameTap>,
    /// Each probe's newest device position, for the view.
    devices: Vec<Option<Vector3<f64>>>,
}

/// Rate and real-time-factor bookkeeping over one report period.
#[derive(Debug, Clone, Copy)]
struct Window {
    wall: f64,
    sim: f64,
    steps: u64,
    dropped: f64,
    solves: PressureSolveTally,
}

impl<'a> SolverLoop<'a> {
    /// Prepares the loop; sim time is due from now.
    pub fn new(
        sim: &'a mut dyn Simulation,
        clock: &'a dyn Clock,
        counters: &'a Counters,
        links: &'a [ProbeLink],
        commands: Receiver<ControlJob>,
        reports: &'a Latest<SolverReport>,
        config: SolverConfig,
    ) -> Self {
        let wall = clock.now_s();
        let sim_time = sim.sim_time();
        counters.set_sim_time(sim_time);
        let active = vec![false; links.len()];
        let devices = vec![None; links.len()];
        let this = Self {
            pacer: RealTimePacer::new(config.max_lag, wall, sim_time),
            window: Window {
                wall,
                sim: sim_time,
                steps: 0,
                dropped: 0.0,
                solves: PressureSolveTally::default(),
            },
            sim,
            clock,
            counters,
            links,
            commands,
            reports,
            config,
            active,
            tap: None,
            devices,
        };
        this.publish_models();
        this
    }

    /// Feeds the view thread from `tap` after every step (at the tap's rate).
    pub fn with_frames(mut self, tap: FrameTap) -> Self {
        self.tap = Some(tap);
        self
    }

    /// Runs [`SolverLoop::tick`] until [`Counters::stop`] is set.
    pub fn run(&mut self) {
        while !self.counters.stopping() {
            self.tick();
        }
    }

    /// One iteration: apply commands and probe targets, then step or sleep
    /// (at most `max_sleep`), and report when a period has passed.
    pub fn tick(&mut self) {
        self.apply_commands();
        self.apply_targets();
        let paused = self.counters.paused.load(Ordering::Relaxed)
            || self.counters.diverged.load(Ordering::Relaxed);
        let now = self.clock.now_s();
        if paused {
            self.publish_models();
            self.sleep_until(now + self.config.max_sleep);
        } else if !self.config.realtime {
            self.step();
        } else {
            match self.pacer.pace(now, self.sim.sim_time()) {
                Pace::Step => self.step(),
                Pace::WaitUntil(t) => self.sleep_until(t.min(now + self.config.max_sleep)),
            }
        }
        self.maybe_report();
    }

    fn sleep_until(&self, t: f64) {
        // Rounded up, so a sleep always reaches the wall time it waits for.
        self.clock.sleep_until_ns((t.max(0.0) * 1e9).ceil() as u64);
    }

    fn step(&mut self) {
        self.sim.step();
        self.window.steps += 1;
        if let Some(s) = self.sim.pressure_solve() {
            self.window.solves.add(&s);
        }
        self.counters.solver_steps.fetch_add(1, Ordering::Relaxed);
        self.counters.set_sim_time(self.sim.sim_time());
        if let Some(why) = self.sim.diverged() {
            // Stopped until a reset: every force fades to zero.
            log::error!("{why}; serving zero force until a reset");
            self.counters.diverged.store(true, Ordering::Relaxed);
        }
        self.publish_models();
        if let Some(tap) = &mut self.tap {
            tap.maybe_take(&*self.sim, &self.devices, self.clock.now_ns());
        }
    }

    /// Hands each probe's contact model to the haptic thread; once the
    /// simulation diverged, a model of zero force and stiffness.
    fn publish_models(&self) {
        let diverged = self.counters.diverged.load(Ordering::Relaxed);
        for (probe, link) in self.links.iter().enumerate() {
            let mut model = self.sim.contact_model(probe);
            if diverged {
                model = ContactModel {
                    f0: Vector3::zeros(),
                    k: nalgebra::Matrix3::zeros(),
                    b: nalgebra::Matrix3::zeros(),
                    in_contact: false,
                    ..model
                };
            }
            link.model.publish(model);
        }
    }

    fn apply_targets(&mut self) {
        for (probe, link) in self.links.iter().enumerate() {
            let Some(target) = link.target.take() else {
                continue;
            };
            self.devices[probe] = Some(target.device);
            if target.active {
                self.sim
                    .set_probe_target(probe, target.position, target.velocity);
            } else if self.active[probe] {
                self.sim.release_probe(probe);
            }
            self.active[probe] = target.active;
        }
    }

    fn apply_commands(&mut self) {
        while let Ok(job) = self.commands.try_recv() {
            let outcome = self.apply(&job.command);
            // A reset or rebuild brings a diverged scene back.
            let diverged = self.sim.diverged().is_some();
            self.counters.diverged.store(diverged, Ordering::Relaxed);
            if let Some(tap) = &mut self.tap {
                tap.refresh_layout(&*self.sim);
            }
            // The requester may have given up waiting; nothing to do then.
            let _ = job.reply.send(outcome);
        }
    }

    fn apply(&mut self, command: &SolverCommand) -> Result<(), String> {
        let now = self.clock.now_s();
        match command {
            SolverCommand::Reset => {
                self.sim.reset();
                self.active.iter_mut().for_each(|a| *a = false);
                self.counters.set_sim_time(self.sim.sim_time());
                self.pacer.reanchor(now, self.sim.sim_time());
                // Rates over a window that spans a reset would be meaningless.
                self.window = Window {
                    wall: now,
                    sim: self.sim.sim_time(),
                    steps: 0,
                    dropped: self.pacer.dropped(),
                    solves: PressureSolveTally::default(),
                };
                self.publish_models();
                Ok(())
            }
            SolverCommand::Pause => {
                self.counters.paused.store(true, Ordering::Relaxed);
                Ok(())
            }
            SolverCommand::Resume => {
                self.counters.paused.store(false, Ordering::Relaxed);
                self.pacer.reanchor(now, self.sim.sim_time());
                Ok(())
            }
            SolverCommand::SetParameter { key, value } => self.sim.set_parameter(key, value),
        }
    }

    fn maybe_report(&mut self) {
        let wall = self.clock.now_s();
        let elapsed = wall - self.window.wall;
        if elapsed < self.config.report_period {
            return;
        }
        let sim = self.sim.sim_time();
        let dropped = self.pacer.dropped() - self.window.dropped;
        let paused = self.counters.paused.load(Ordering::Relaxed);
        let report = SolverReport {
            particle_count: self.sim.particle_count(),
            effects: self.sim.active_effects(),
            stages: self.sim.stage_seconds(),
            solver_rate_hz: self.window.steps as f64 / elapsed,
            real_time_factor: (sim - self.window.sim) / elapsed,
            dropped_sim_time: dropped,
            fluid_method: self.sim.fluid_method(),
            pressure_iterations: self.window.solves.iterations_per_step(),
            density_error: self.window.solves.mean_density_error(),
        };
        let behind = self.config.realtime && !paused && dropped > 0.0;
        if behind {
            log::warn!(
                "solver behind real time: real-time factor {:.2}, {:.3} s of sim time \
                 dropped in the last {:.1} s (scene too heavy for this machine)",
                report.real_time_factor,
                dropped,
                elapsed
            );
        }
        self.counters.solver_behind.store(behind, Ordering::Relaxed);
        self.reports.publish(report);
        self.window = Window {
            wall,
            sim,
            steps: 0,
            dropped: self.pacer.dropped(),
            solves: PressureSolveTally::default(),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::clock::MockClock;
    use crossbeam::channel::bounded;

    /// A fixture whose step costs `cost` of mock wall time and advances sim time by `dt`.
    struct Ticker<'c> {
        clock: &'c MockClock,
        dt: f64,
        cost_ns: u64,
        t: f64,
        targets: Vec<Option<Vector3<f64>>>,
        params: Vec<(String, String)>,
    }

    impl<'c> Ticker<'c> {
        fn new(clock: &'c MockClock, dt: f64, cost_ns: u64) -> Self {
            Self {
                clock,
                dt,
                cost_ns,
                t: 0.0,
                targets: vec![None; 2],
                params: vec![],
            }
        }
    }

    impl Simulation for Ticker<'_> {
        fn step(&mut self) -> f64 {
            self.clock.advance_ns(self.cost_ns);
            self.t += self.dt;
            self.dt
        }
        fn sim_time(&self) -> f64 {
            self.t
        }
        fn set_probe_target(&mut self, probe: usize, position: Vector3<f64>, _: Vector3<f64>) {
            self.targets[probe] = Some(position);
        }
        fn release_probe(&mut self, probe: usize) {
            self.targets[probe] = None;
        }
        fn contact_model(&self, _: usize) -> ContactModel {
            ContactModel {
                sim_time: self.t,
                ..ContactModel::default()
            }
        }
        fn max_probes(&self) -> usize {
            2
        }
        fn reset(&mut self) {
            self.t = 0.0;
        }
        fn set_parameter(&mut self, key: &str, value: &str) -> Result<(), String> {
            if key == "bad" {
                return Err("no such key".into());
            }
            self.params.push((key.into(), value.into()));
            Ok(())
        }
        fn particle_count(&self) -> usize {
            7
        }
        fn active_effects(&self) -> Vec<String> {
            vec!["ticker".into()]
        }
        fn stage_seconds(&self) -> Vec<(String, f64)> {
            vec![("step".into(), 0.0)]
        }
    }

    fn run_for(lp: &mut SolverLoop, clock: &MockClock, wall_s: f64) {
        let end = clock.now_ns() + (wall_s * 1e9) as u64;
        while clock.now_ns() < end {
            lp.tick();
        }
    }

    #[test]
    fn sim_time_tracks_wall_time_when_steps_are_cheap() {
        let clock = MockClock::new(0);
        let mut sim = Ticker::new(&clock, 1e-3, 100_000);
        let (counters, links, reports) = (
            Counters::default(),
            [ProbeLink::default()],
            Latest::default(),
        );
        let (_tx, rx) = bounded(1);
        let mut lp = SolverLoop::new(
            &mut sim,
            &clock,
            &counters,
            &links,
            rx,
            &reports,
            SolverConfig::default(),
        );
        run_for(&mut lp, &clock, 2.5);
        let report = reports.take().expect("a report per second");
        assert!((report.real_time_factor - 1.0).abs() < 0.01, "{report:?}");
        assert!((report.solver_rate_hz - 1000.0).abs() < 10.0, "{report:?}");
        assert!(!counters.solver_behind.load(Ordering::Relaxed));
        assert!((counters.sim_time() - clock.now_s()).abs() <= 2e-3);
    }

    #[test]
    fn too_heavy_scene_reports_behind_with_real_time_factor_of_cost_ratio() {
        let clock = MockClock::new(0);
        // Each 1 ms step costs 4 ms of wall time: real-time factor 0.25.
        let mut sim = Ticker::new(&clock, 1e-3, 4_000_000);
        let (counters, links, reports) = (
            Counters::default(),
            [ProbeLink::default()],
            Latest::default(),
        );
        let (_tx, rx) = bounded(1);
        let config = SolverConfig::default();
        let mut lp = SolverLoop::new(&mut sim, &clock, &counters, &links, rx, &reports, config);
        run_for(&mut lp, &clock, 3.0);
        let report = reports.take().unwrap();
        assert!((report.real_time_factor - 0.25).abs() < 0.01, "{report:?}");
        assert!(report.dropped_sim_time > 0.5, "{report:?}");
        assert!(counters.solver_behind.load(Ordering::Relaxed));
        // The pacer dropped the excess instead of catching up forever.
        let behind_wall = clock.now_s() - counters.sim_time();
        assert!(behind_wall > 2.0, "{behind_wall}");
    }

    #[test]
    fn pacer_lag_never_exceeds_max_lag_after_a_stall() {
        let mut pacer = RealTimePacer::new(0.05, 0.0, 0.0);
        assert_eq!(pacer.pace(1.0, 0.0), Pace::Step);
        assert!((pacer.dropped() - 0.95).abs() < 1e-12);
        // Catching up: after 0.05 s of sim the pacer waits again.
        assert_eq!(pacer.pace(1.0, 0.051), Pace::WaitUntil(1.001));
    }

    #[test]
    fn commands_pause_resume_reset_and_set_parameter_are_applied_between_steps() {
        let clock = MockClock::new(0);
        let mut sim = Ticker::new(&clock, 1e-3, 0);
        let (counters, links, reports) = (
            Counters::default(),
            [ProbeLink::default(), ProbeLink::default()],
            Latest::default(),
        );
        let (tx, rx) = bounded(4);
        let mut lp = SolverLoop::new(
            &mut sim,
            &clock,
            &counters,
            &links,
            rx,
            &reports,
            SolverConfig::default(),
        );
        run_for(&mut lp, &clock, 0.1);
        let send = |command| {
            let (reply, outcome) = bounded(1);
            tx.send(ControlJob { command, reply }).unwrap();
            outcome
        };
        let paused = send(SolverCommand::Pause);
        lp.tick();
        assert_eq!(paused.try_recv(), Ok(Ok(())));
        let t_paused = counters.sim_time();
        run_for(&mut lp, &clock, 0.1);
        assert_eq!(counters.sim_time(), t_paused);
        let resumed = send(SolverCommand::Resume);
        run_for(&mut lp, &clock, 0.1);
        assert_eq!(resumed.try_recv(), Ok(Ok(())));
        assert!((counters.sim_time() - t_paused - 0.1).abs() < 2e-3);
        let refused = send(SolverCommand::SetParameter {
            key: "bad".into(),
            value: "1".into(),
        });
        let reset = send(SolverCommand::Reset);
        lp.tick();
        assert_eq!(refused.try_recv(), Ok(Err("no such key".into())));
        assert_eq!(reset.try_recv(), Ok(Ok(())));
        assert!(counters.sim_time() <= 1e-3);
    }

    #[test]
    fn probe_targets_reach_the_simulation_and_silence_releases_the_probe() {
        let clock = MockClock::new(0);
        let mut sim = Ticker::new(&clock, 1e-3, 0);
        let (counters, links, reports) = (
            Counters::default(),
            [ProbeLink::default(), ProbeLink::default()],
            Latest::default(),
        );
        let (_tx, rx) = bounded(1);
        let target = |x: f64, active| crate::runtime::shared::ProbeTarget {
            position: Vector3::new(x, 0.0, 0.0),
            velocity: Vector3::zeros(),
            active,
            device: Vector3::new(x, 0.0, 0.0),
        };
        {
            let mut lp = SolverLoop::new(
                &mut sim,
                &clock,
                &counters,
                &links,
                rx,
                &reports,
                SolverConfig::default(),
            );
            links[1].target.publish(target(1.0, true));
            links[1].target.publish(target(2.0, true));
            lp.tick();
            assert!(links[0].model.take().is_some());
        }
        assert_eq!(sim.targets[1], Some(Vector3::new(2.0, 0.0, 0.0)));
        assert_eq!(sim.targets[0], None);
        let (_tx, rx) = bounded(1);
        let mut lp = SolverLoop::new(
            &mut sim,
            &clock,
            &counters,
            &links,
            rx,
            &reports,
            SolverConfig::default(),
        );
        links[1].target.publish(target(2.0, true));
        lp.tick();
        links[1].target.publish(target(2.0, false));
        lp.tick();
        drop(lp);
        assert_eq!(sim.targets[1], None);
    }
}
