//! [`DeviceLoop`]: runs any [`HapticDevice`] against a server at a fixed
//! rate, measuring its own period jitter and the round trip, until its
//! duration has passed or a stop flag is set ([`DeviceLoop::run_until`]);
//! or one tick at a time from the caller's own scheduler
//! ([`DeviceLoop::step`]), which is what the loops run.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use hdrhistogram::Histogram;
use sphaptic_proto::{ContactForce, ProbePose, force_flags};

use crate::client::{Client, ExchangeError};
use crate::device::{HapticDevice, Wrench};
use crate::model::{ForceSource, LateAnswers};
use crate::time::{monotonic_ns, nanos, request_fifo, sleep_until_ns, tighten_timer_slack};
use crate::watchdog::Watchdog;
use crate::workspace_map::WorkspaceMap;

/// One tick as the loop saw it.
#[derive(Debug, Clone, Copy)]
pub struct Tick {
    /// Loop time (s since start).
    pub t: f64,
    /// The pose sent (scene frame, with `seq` as sent).
    pub pose: ProbePose,
    /// The answer, if one arrived before the deadline.
    pub answer: Option<ContactForce>,
    /// Where the force came from: the answer, the newest answer's model,
    /// or neither (stale: the watchdog's hold or zero).
    pub source: ForceSource,
    /// Answers to earlier ticks' poses that arrived during this tick.
    pub late: LateAnswers,
    /// The force commanded after the watchdog (N, scene frame; the device
    /// got it through the loop's [`WorkspaceMap`]).
    pub commanded: [f64; 3],
    /// The torque commanded after the watchdog (N·m, scene frame).
    pub commanded_torque: [f64; 3],
    /// Round trip from publication to answer (ns), if answered.
    pub round_trip_ns: Option<u64>,
    /// The device-side passivity observer's energy after this tick (J;
    /// [`crate::TickForce::observer_energy`]).
    pub observer_energy: f64,
}

/// What a run measured.
#[derive(Debug, Clone)]
pub struct LoopStats {
    /// Ticks run.
    pub ticks: u64,
    /// Round trips of answered ticks (ns).
    pub round_trip_ns: Histogram<u64>,
    /// Deviation of each period from nominal, absolute (ns).
    pub period_jitter_ns: Histogram<u64>,
    /// Ticks whose answer did not arrive within the deadline
    /// (`model_rendered + stale_ticks`).
    pub deadline_misses: u64,
    /// Ticks answered within the deadline.
    pub answered: u64,
    /// Late ticks rendered from the newest answer's model.
    pub model_rendered: u64,
    /// Late ticks without a young enough model (the watchdog held or
    /// zeroed the force).
    pub stale_ticks: u64,
    /// Ticks on which the device-side passivity controller added damping
    /// ([`crate::TickCounts::damped`]).
    pub damped_ticks: u64,
    /// Answers that arrived after their tick had given up.
    pub stale_answers: u64,
    /// Answers flagged `REJECTED`.
    pub rejected: u64,
    /// Answers flagged `MODEL_STALE`.
    pub model_stale: u64,
    /// Watchdog trips during this run.
    pub watchdog_trips: u64,
    /// Whether the loop thread ran SCHED_FIFO (see [`DeviceLoop::realtime`]).
    pub realtime: bool,
    /// Whether the run ended because its stop flag was set (rather than
    /// because its duration passed); see [`DeviceLoop::run_until`].
    pub stopped: bool,
}

impl LoopStats {
    /// Empty statistics; histograms cover 1 ns to 60 s at 3 significant digits.
    pub fn new() -> Self {
        let h = || Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid bounds");
        Self {
            ticks: 0,
            round_trip_ns: h(),
            period_jitter_ns: h(),
            deadline_misses: 0,
            answered: 0,
            model_rendered: 0,
            stale_ticks: 0,
            damped_ticks: 0,
            stale_answers: 0,
            rejected: 0,
            model_stale: 0,
            watchdog_trips: 0,
            realtime: false,
            stopped: false,
        }
    }
}

impl Default for LoopStats {
    fn default() -> Self {
        Self::new()
    }
}

/// Why a run stopped early.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LoopError {
    /// iceoryx2 failed (not a timeout: those are counted as misses).
    #[error(transparent)]
    Exchange(#[from] ExchangeError),
}

/// Runs a device at `rate_hz` with a per-tick deadline and a watchdog.
#[derive(Debug, Clone, Copy)]
pub struct DeviceLoop {
    period_ns: u64,
    deadline: Duration,
    watchdog: Watchdog,
    map: WorkspaceMap,
    realtime_priority: Option<i32>,
}

impl DeviceLoop {
    /// A loop at `rate_hz`; deadline one period, watchdog timeout 10 periods.
    pub fn new(rate_hz: f64) -> Self {
        let period_ns = (1e9 / rate_hz) as u64;
        Self {
            period_ns,
            deadline: Duration::from_nanos(period_ns),
            watchdog: Watchdog::new(Duration::from_nanos(10 * period_ns)),
            map: WorkspaceMap::identity(),
            realtime_priority: None,
        }
    }

    /// Ask for SCHED_FIFO at `priority` for the loop's thread (a device
    /// servo loop usually has it); if refused the loop runs normally and
    /// [`LoopStats::realtime`] is false. Default: not asked.
    pub fn realtime(mut self, priority: i32) -> Self {
        self.realtime_priority = Some(priority);
        self
    }

    /// How long each tick waits for its answer.
    pub fn deadline(mut self, deadline: Duration) -> Self {
        self.deadline = deadline;
        self
    }

    /// How long without a fresh answer before commanding zero force.
    pub fn watchdog_timeout(mut self, timeout: Duration) -> Self {
        self.watchdog = Watchdog::new(timeout);
        self
    }

    /// The device's axes and units (default [`WorkspaceMap::identity`]):
    /// each pose the device reads is mapped into the scene
    /// ([`WorkspaceMap::pose_to_scene`]) before it is sent, and each
    /// commanded force and torque back into the device's frame
    /// ([`WorkspaceMap::vector_to_device`]) before it is written.
    pub fn map(mut self, map: WorkspaceMap) -> Self {
        self.map = map;
        self
    }

    /// The watchdog's state (its trips since the loop was made).
    pub fn watchdog(&self) -> &Watchdog {
        &self.watchdog
    }

    /// One tick at loop time `t` (s), for a caller that runs its own
    /// scheduler (a vendor servo callback, a game loop): reads the pose,
    /// maps it into the scene, renders it ([`Client::render`]: the answer
    /// within the deadline, or the newest answer's model at this pose when
    /// the answer is late), passes the force and torque through the
    /// watchdog (an answered tick is fresh now, a model-rendered one as of
    /// its answer's arrival, a stale one holds or zeroes), maps them back to
    /// the device's frame and writes them. Returns the tick's record;
    /// [`DeviceLoop::run`] and [`DeviceLoop::run_until`] are loops over
    /// this. Call it at the device's rate; a tick it does not call is a
    /// tick the device keeps its last command.
    pub fn step<D: HapticDevice + ?Sized>(
        &mut self,
        client: &mut Client,
        device: &mut D,
        t: f64,
    ) -> Result<Tick, LoopError> {
        let mut pose = self.map.pose_to_scene(&device.read_pose(t));
        pose.client_time_ns = monotonic_ns();
        let sent_at = pose.client_time_ns;
        let tick = client.render(pose, self.deadline)?;
        pose.seq = tick.seq;
        pose.probe_id = client.probe_id();
        let now = monotonic_ns();
        let commanded = match (tick.source, tick.answer) {
            // The answer's flags, with the force render passed on (the
            // device-side passivity controller may have damped it).
            (ForceSource::Answered, Some(answer)) => self.watchdog.filter(
                Some(&ContactForce {
                    force: tick.force,
                    ..answer
                }),
                now,
            ),
            (ForceSource::Model { age_ns, .. }, _) => self.watchdog.fresh(
                Wrench {
                    force: tick.force,
                    torque: tick.torque,
                },
                now.saturating_sub(age_ns),
            ),
            _ => self.watchdog.filter(None, now),
        };
        device.write_wrench(
            Wrench {
                force: self.map.vector_to_device(&commanded.force),
                torque: self.map.vector_to_device(&commanded.torque),
            },
            t,
        );
        Ok(Tick {
            t,
            pose,
            answer: tick.answer,
            source: tick.source,
            late: client.take_late_answers(),
            commanded: commanded.force,
            commanded_torque: commanded.torque,
            round_trip_ns: tick.answer.map(|_| now - sent_at),
            observer_energy: tick.observer_energy,
        })
    }

    /// Runs `duration` of ticks ([`DeviceLoop::step`]: read the pose, render
    /// it, pass the force through the watchdog, write it), calling `on_tick`
    /// after each. A server that
    /// stops answering is survived (the watchdog zeroes the force); only
    /// iceoryx2 failures end the run early. At the end the device is
    /// commanded zero force once, as in [`DeviceLoop::run_until`].
    pub fn run<D: HapticDevice + ?Sized>(
        &mut self,
        client: &mut Client,
        device: &mut D,
        duration: Duration,
        on_tick: impl FnMut(&Tick),
    ) -> Result<LoopStats, LoopError> {
        self.run_until(
            client,
            device,
            Some(duration),
            &AtomicBool::new(false),
            on_tick,
        )
    }

    /// Runs ticks as [`DeviceLoop::run`] does until `stop` is set or
    /// `duration` has passed (`None`: until `stop` only). `stop` is checked
    /// before each tick's sleep and again after it, so a flag set by a
    /// signal handler (which also cuts the sleep short) ends the loop before
    /// the next tick; the tick in progress is completed, never cut in half.
    /// [`LoopStats::stopped`] says whether `stop` ended it.
    ///
    /// However the run ends (duration, stop flag, or an iceoryx2 failure),
    /// the device is then commanded zero force and torque once
    /// (`write_wrench(Wrench::ZERO, t)` with the loop time of the end), so
    /// it is not left rendering the last force.
    ///
    /// `on_tick` may end the run itself by setting a flag it shares with
    /// `stop`.
    pub fn run_until<D: HapticDevice + ?Sized>(
        &mut self,
        client: &mut Client,
        device: &mut D,
        duration: Option<Duration>,
        stop: &AtomicBool,
        on_tick: impl FnMut(&Tick),
    ) -> Result<LoopStats, LoopError> {
        let start = monotonic_ns();
        let outcome = self.ticks(client, device, start, duration, stop, on_tick);
        let t = monotonic_ns().saturating_sub(start) as f64 * 1e-9;
        device.write_wrench(Wrench::ZERO, t);
        outcome
    }

    fn ticks<D: HapticDevice + ?Sized>(
        &mut self,
        client: &mut Client,
        device: &mut D,
        start: u64,
        duration: Option<Duration>,
        stop: &AtomicBool,
        mut on_tick: impl FnMut(&Tick),
    ) -> Result<LoopStats, LoopError> {
        tighten_timer_slack();
        let mut stats = LoopStats::new();
        if let Some(priority) = self.realtime_priority {
            stats.realtime = request_fifo(priority).is_ok();
        }
        let stale_before = client.stale_answers();
        let trips_before = self.watchdog.trips();
        let counts_before = client.tick_counts();
        let _ = client.take_late_answers();
        let end = duration.map_or(u64::MAX, |d| start.saturating_add(nanos(d)));
        let mut due = start;
        let mut last_wake: Option<u64> = None;
        while due < end {
            if stop.load(Ordering::Acquire) {
                stats.stopped = true;
                break;
            }
            sleep_until_ns(due);
            if stop.load(Ordering::Acquire) {
                stats.stopped = true;
                break;
            }
            let wake = monotonic_ns();
            if let Some(prev) = last_wake {
                let period = wake - prev;
                let _ = stats
                    .period_jitter_ns
                    .record(period.abs_diff(self.period_ns).max(1));
            }
            last_wake = Some(wake);
            let tick = self.step(client, device, (wake - start) as f64 * 1e-9)?;
            match (&tick.answer, tick.round_trip_ns) {
                (Some(f), Some(round_trip)) => {
                    let _ = stats.round_trip_ns.record(round_trip.max(1));
                    if f.flags & force_flags::REJECTED != 0 {
                        stats.rejected += 1;
                    }
                    if f.flags & force_flags::MODEL_STALE != 0 {
                        stats.model_stale += 1;
                    }
                }
                _ => stats.deadline_misses += 1,
            }
            stats.ticks += 1;
            on_tick(&tick);
            due += self.period_ns;
            // After a stall, skip missed ticks instead of bursting.
            if due + self.period_ns < monotonic_ns() {
                due = monotonic_ns();
            }
        }
        stats.stale_answers = client.stale_answers() - stale_before;
        let counts = client.tick_counts().since(&counts_before);
        stats.answered = counts.answered;
        stats.model_rendered = counts.model_rendered;
        stats.stale_ticks = counts.stale;
        stats.damped_ticks = counts.damped;
        stats.watchdog_trips = self.watchdog.trips() - trips_before;
        Ok(stats)
    }
}
