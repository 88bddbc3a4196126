//! The daemon's status: [`ServerStatus`] built from the counters and the
//! newest solver report, and the once-a-second stdout line.

use std::sync::atomic::Ordering;

use sphaptic_proto::{
    MAX_EFFECTS, MAX_STAGES, ServerStatus, decode_str, encode_str_truncated, status_flags,
};

use crate::runtime::clock::{Clock, MonotonicClock};
use crate::runtime::shared::Counters;
use crate::runtime::solver::SolverReport;

/// Builds [`ServerStatus`] from the counters and the newest solver report.
pub struct StatusBuilder {
    /// The newest solver report.
    pub report: SolverReport,
    last_wall: f64,
    last_answered: u64,
    max_probes: usize,
}

impl StatusBuilder {
    /// A builder whose first haptic rate is counted from `now` (s).
    pub fn new(now: f64, max_probes: usize) -> Self {
        Self {
            report: SolverReport::default(),
            last_wall: now,
            last_answered: 0,
            max_probes,
        }
    }

    /// The status at wall time `now` (s); the haptic rate is over the time since the last call.
    pub fn build(&mut self, now: f64, c: &Counters) -> ServerStatus {
        let answered = c.poses_answered.load(Ordering::Relaxed);
        let elapsed = (now - self.last_wall).max(1e-9);
        let haptic_rate_hz = (answered - self.last_answered) as f64 / elapsed;
        self.last_wall = now;
        self.last_answered = answered;
        let r = &self.report;
        let mut s = ServerStatus {
            server_time_ns: MonotonicClock.now_ns(),
            particle_count: r.particle_count as u64,
            solver_steps: c.solver_steps.load(Ordering::Relaxed),
            poses_answered: answered,
            rejected_poses: c.rejected_poses.load(Ordering::Relaxed),
            stale_answers: c.stale_answers.load(Ordering::Relaxed),
            version_mismatches: c.version_mismatches.load(Ordering::Relaxed),
            sim_time: c.sim_time(),
            solver_rate_hz: r.solver_rate_hz,
            haptic_rate_hz,
            real_time_factor: r.real_time_factor,
            pressure_iterations: r.pressure_iterations,
            density_error: r.density_error,
            fluid_method: encode_str_truncated(r.fluid_method),
            connected_probes: c.connected_probes.load(Ordering::Relaxed),
            max_probes: self.max_probes as u32,
            effect_count: r.effects.len().min(MAX_EFFECTS) as u32,
            stage_count: r.stages.len().min(MAX_STAGES) as u32,
            ..ServerStatus::default()
        };
        for (slot, name) in s.effect_names.iter_mut().zip(&r.effects) {
            *slot = encode_str_truncated(name);
        }
        for ((slot, seconds), (name, t)) in s
            .stage_names
            .iter_mut()
            .zip(s.stage_seconds.iter_mut())
            .zip(&r.stages)
        {
            *slot = encode_str_truncated(name);
            *seconds = *t;
        }
        if c.paused.load(Ordering::Relaxed) {
            s.flags |= status_flags::PAUSED;
        }
        if c.solver_behind.load(Ordering::Relaxed) {
            s.flags |= status_flags::SOLVER_BEHIND;
        }
        if c.diverged.load(Ordering::Relaxed) {
            s.flags |= status_flags::DIVERGED;
        }
        s
    }
}

/// The once-a-second stdout line.
pub fn status_line(s: &ServerStatus) -> String {
    let mut line = format!(
        "sphaptic: t={:.2}s haptic {:.0} Hz | solver {:.0} Hz | RTF {:.2} | probes {}/{} | rejected {} | stale {}",
        s.sim_time,
        s.haptic_rate_hz,
        s.solver_rate_hz,
        s.real_time_factor,
        s.connected_probes,
        s.max_probes,
        s.rejected_poses,
        s.stale_answers
    );
    if s.pressure_iterations > 0.0 {
        line.push_str(&format!(
            " | {} {:.1} it/step, density error {:.3} %",
            decode_str(&s.fluid_method),
            s.pressure_iterations,
            100.0 * s.density_error
        ));
    }
    if s.flags & status_flags::PAUSED != 0 {
        line.push_str(" | PAUSED");
    }
    if s.flags & status_flags::SOLVER_BEHIND != 0 {
        line.push_str(" | SOLVER BEHIND");
    }
    if s.flags & status_flags::DIVERGED != 0 {
        line.push_str(" | DIVERGED (zero force; reset to restart)");
    }
    line
}
