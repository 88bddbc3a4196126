//! The client's side of the answer model (`docs/protocol.md`, "The answer
//! model"): the newest answer's model kept by [`LatestModel`], what a tick
//! rendered ([`TickForce`], [`ForceSource`]), the per-tick counts
//! ([`TickCounts`]), the late answers a tick saw ([`LateAnswers`]) and
//! the error of model-rendered forces against those later answers
//! ([`ModelErrorMeter`]).
//! The model's law itself is [`sphaptic_proto::model::AnswerModel`].

use std::time::Duration;

use sphaptic_proto::model::AnswerModel;
use sphaptic_proto::{ContactForce, ProbePose, pose_flags, qos};

use crate::device_loop::Tick;
use crate::time::nanos;

/// Where a tick's force came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ForceSource {
    /// The answer to this tick's pose arrived within the deadline.
    Answered,
    /// The answer was late; the force is the newest answer's model at this
    /// tick's pose.
    Model {
        /// `seq` of the answer whose model was rendered.
        seq: u64,
        /// Its age at this tick (ns since it arrived).
        age_ns: u64,
    },
    /// The answer was late and no model was young enough: the caller's
    /// watchdog holds or zeroes the force.
    Stale,
}

/// The force of one tick and where it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickForce {
    /// `seq` the tick's pose was sent with.
    pub seq: u64,
    /// Force for the device (N): the answer's, the model's (finite, within
    /// the answer's `max_force`), or zero when stale; with the device-side
    /// passivity controller's damping when it acted
    /// ([`crate::ClientBuilder::passivity_control`]).
    pub force: [f64; 3],
    /// Torque for the device (N·m), zero when stale.
    pub torque: [f64; 3],
    /// Where `force` came from.
    pub source: ForceSource,
    /// The answer, when it came in time (as the server sent it: `force`
    /// above is what the device gets).
    pub answer: Option<ContactForce>,
    /// The force limit of this tick (N): the answer's or the rendered
    /// model's `max_force`; zero when stale or rejected.
    pub max_force: f64,
    /// Series damping the device-side passivity controller added to this
    /// tick's force (N·s/m); zero when the port's energy stayed
    /// non-negative ([`crate::passivity::DevicePort`]).
    pub damping: f64,
    /// The device-side passivity observer's energy after this tick (J):
    /// what the device's port has absorbed since connecting, negative if it
    /// created energy.
    pub observer_energy: f64,
}

/// Ticks by [`ForceSource`] since the client connected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TickCounts {
    /// Ticks answered within their deadline.
    pub answered: u64,
    /// Late ticks rendered from the newest answer's model.
    pub model_rendered: u64,
    /// Late ticks without a young enough model.
    pub stale: u64,
    /// Ticks (of any source) on which the device-side passivity controller
    /// added damping.
    pub damped: u64,
}

impl TickCounts {
    /// The counts of `self` not yet in `earlier` (`self − earlier`).
    pub fn since(&self, earlier: &TickCounts) -> TickCounts {
        TickCounts {
            answered: self.answered - earlier.answered,
            model_rendered: self.model_rendered - earlier.model_rendered,
            stale: self.stale - earlier.stale,
            damped: self.damped - earlier.damped,
        }
    }

    pub(crate) fn count(&mut self, source: &ForceSource) {
        match source {
            ForceSource::Answered => self.answered += 1,
            ForceSource::Model { .. } => self.model_rendered += 1,
            ForceSource::Stale => self.stale += 1,
        }
    }
}

/// Answers that arrived after their own tick had given up, `(seq, force)`,
/// as one exchange received them (at most [`qos::FORCE_BUFFER`]; more
/// cannot be buffered).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateAnswers {
    entries: [(u64, [f64; 3]); qos::FORCE_BUFFER],
    len: usize,
}

impl Default for LateAnswers {
    fn default() -> Self {
        Self {
            entries: [(0, [0.0; 3]); qos::FORCE_BUFFER],
            len: 0,
        }
    }
}

impl LateAnswers {
    /// The late answers, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &(u64, [f64; 3])> {
        self.entries[..self.len].iter()
    }

    /// Records one; beyond the capacity the oldest is dropped.
    pub(crate) fn push(&mut self, seq: u64, force: [f64; 3]) {
        if self.len == self.entries.len() {
            self.entries.rotate_left(1);
            self.len -= 1;
        }
        self.entries[self.len] = (seq, force);
        self.len += 1;
    }
}

/// The newest answer's [`AnswerModel`] and when it arrived, rendered only
/// while younger than both the client's bound and the answer's own
/// `model_valid_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatestModel {
    newest: Option<(AnswerModel, u64)>,
    max_age_ns: u64,
}

impl LatestModel {
    /// No model yet; models older than `max_age` are not rendered.
    pub fn new(max_age: Duration) -> Self {
        Self {
            newest: None,
            max_age_ns: nanos(max_age),
        }
    }

    /// Keeps `answer`'s model, received at `now_ns`, if it answers a later
    /// pose than the kept one and has a usable model (see
    /// [`AnswerModel::of`]).
    pub fn offer(&mut self, answer: &ContactForce, now_ns: u64) {
        if self.newest.is_some_and(|(m, _)| m.seq >= answer.seq) {
            return;
        }
        if let Some(model) = AnswerModel::of(answer) {
            self.newest = Some((model, now_ns));
        }
    }

    /// The force of the kept model at `pose` and `now_ns`, with the pose's
    /// velocity when it carries [`pose_flags::HAS_VELOCITY`] and the
    /// answer's otherwise (no damping change); [`ForceSource::Stale`] and
    /// zero force if there is none or it is too old.
    pub fn render(&self, pose: &ProbePose, now_ns: u64) -> TickForce {
        let stale = TickForce {
            seq: pose.seq,
            force: [0.0; 3],
            torque: [0.0; 3],
            source: ForceSource::Stale,
            answer: None,
            max_force: 0.0,
            damping: 0.0,
            observer_energy: 0.0,
        };
        let Some((model, received)) = self.newest else {
            return stale;
        };
        let age_ns = now_ns.saturating_sub(received);
        let valid_ns = (model.valid_s() * 1e9).min(u64::MAX as f64) as u64;
        if age_ns > self.max_age_ns.min(valid_ns) {
            return stale;
        }
        let velocity = if pose.flags & pose_flags::HAS_VELOCITY != 0 {
            pose.linear_velocity
        } else {
            model.velocity()
        };
        TickForce {
            seq: pose.seq,
            force: model.force_at(&pose.position, &velocity),
            torque: model.torque(),
            source: ForceSource::Model {
                seq: model.seq,
                age_ns,
            },
            answer: None,
            max_force: model.max_force(),
            damping: 0.0,
            observer_energy: 0.0,
        }
    }
}

/// `force` with its change from `previous` limited to `max_change` (N):
/// `previous + (force − previous) · min(1, max_change / |force − previous|)`,
/// the server proxy's force-rate limit (`server/src/haptics/proxy.rs`,
/// `Proxy::limit`) applied by the client to a model-rendered tick, with
/// `max_change = max_force_rate · dt`. Between two forces inside the
/// `max_force` ball, the result stays inside it.
pub fn rate_limited(previous: [f64; 3], force: [f64; 3], max_change: f64) -> [f64; 3] {
    let change = [
        force[0] - previous[0],
        force[1] - previous[1],
        force[2] - previous[2],
    ];
    let norm = (change[0] * change[0] + change[1] * change[1] + change[2] * change[2]).sqrt();
    if norm <= max_change || !norm.is_finite() {
        return force;
    }
    let scale = max_change.max(0.0) / norm;
    [
        previous[0] + change[0] * scale,
        previous[1] + change[1] * scale,
        previous[2] + change[2] * scale,
    ]
}

/// Model-rendered ticks against the answer to the same pose that arrived
/// later (N).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct ModelError {
    /// Model-rendered ticks whose late answer arrived and was matched.
    pub n: u64,
    /// RMS of `|rendered − answer|`.
    pub rms: f64,
    /// Largest `|rendered − answer|`.
    pub max: f64,
    /// RMS of `|answer|` over the same ticks.
    pub answer_rms: f64,
    /// `rms / answer_rms` (0 when the answers were all zero).
    pub relative: f64,
    /// RMS of `|held − answer|`, `held` the force of the answer whose model
    /// was rendered: what re-using the last force would have cost.
    pub hold_rms: f64,
}

/// Accumulates [`ModelError`] from the ticks of a run: the forces rendered
/// from the model and every answer's force, by `seq`, in rings of
/// [`ModelErrorMeter::WINDOW`] slots (no allocation inside the loop), until the
/// late answer to a rendered tick arrives.
pub struct ModelErrorMeter {
    /// `(seq, rendered force, seq of the answer whose model was rendered)`.
    rendered: [(u64, [f64; 3], u64); Self::WINDOW],
    /// `(seq, answered force)`.
    answers: [(u64, [f64; 3]); Self::WINDOW],
    sum_error: f64,
    sum_answer: f64,
    sum_hold: f64,
    max: f64,
    n: u64,
}

impl ModelErrorMeter {
    /// Seqs a rendered tick waits for its answer: a round trip of up to
    /// 256 ticks (256 ms at 1 kHz, e.g. 50 ms each way across a network
    /// bridge, README "Remote devices").
    const WINDOW: usize = 256;

    /// No ticks yet.
    pub fn new() -> Self {
        Self {
            rendered: [(0, [0.0; 3], 0); Self::WINDOW],
            answers: [(0, [0.0; 3]); Self::WINDOW],
            sum_error: 0.0,
            sum_answer: 0.0,
            sum_hold: 0.0,
            max: 0.0,
            n: 0,
        }
    }

    fn slot(seq: u64) -> usize {
        (seq % Self::WINDOW as u64) as usize
    }

    /// Takes one tick of a [`crate::DeviceLoop`] run (its `on_tick`).
    pub fn tick(&mut self, tick: &Tick) {
        let distance = |v: [f64; 3], w: [f64; 3]| {
            ((v[0] - w[0]).powi(2) + (v[1] - w[1]).powi(2) + (v[2] - w[2]).powi(2)).sqrt()
        };
        if let Some(a) = &tick.answer {
            self.answers[Self::slot(a.seq)] = (a.seq, a.force);
        }
        for &(seq, force) in tick.late.iter() {
            self.answers[Self::slot(seq)] = (seq, force);
            let (rendered_seq, rendered, model_seq) = self.rendered[Self::slot(seq)];
            if rendered_seq != seq || seq == 0 {
                continue;
            }
            self.rendered[Self::slot(seq)].0 = 0;
            let (held_seq, held) = self.answers[Self::slot(model_seq)];
            let held = if held_seq == model_seq {
                held
            } else {
                [0.0; 3]
            };
            let error = distance(rendered, force);
            self.sum_error += error * error;
            self.sum_answer += distance(force, [0.0; 3]).powi(2);
            self.sum_hold += distance(held, force).powi(2);
            self.max = self.max.max(error);
            self.n += 1;
        }
        if let ForceSource::Model { seq: model_seq, .. } = tick.source {
            let seq = tick.pose.seq;
            self.rendered[Self::slot(seq)] = (seq, tick.commanded, model_seq);
        }
    }

    /// The error over the ticks so far.
    pub fn result(&self) -> ModelError {
        let n = self.n.max(1) as f64;
        let rms = (self.sum_error / n).sqrt();
        let answer_rms = (self.sum_answer / n).sqrt();
        ModelError {
            n: self.n,
            rms,
            max: self.max,
            answer_rms,
            relative: if answer_rms > 0.0 {
                rms / answer_rms
            } else {
                0.0
            },
            hold_rms: (self.sum_hold / n).sqrt(),
        }
    }
}

impl Default for ModelErrorMeter {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn answer(seq: u64, force_z: f64) -> ContactForce {
        let mut stiffness = [0.0; 9];
        stiffness[8] = 400.0;
        let mut damping = [0.0; 9];
        damping[8] = 1.0;
        ContactForce {
            seq,
            force: [0.0, 0.0, force_z],
            device_position: [0.0, 0.0, -0.001],
            stiffness,
            damping,
            max_force: 3.0,
            model_valid_s: 0.005,
            ..ContactForce::default()
        }
    }

    fn pose_at(z: f64) -> ProbePose {
        ProbePose {
            position: [0.0, 0.0, z],
            ..ProbePose::default()
        }
    }

    #[test]
    fn renders_the_newest_model_until_the_tighter_age_bound() {
        let mut latest = LatestModel::new(Duration::from_millis(10));
        assert_eq!(latest.render(&pose_at(0.0), 0).source, ForceSource::Stale);
        latest.offer(&answer(5, 0.4), 1_000);
        latest.offer(&answer(4, 9.9), 2_000); // older pose: ignored
        let t = latest.render(&pose_at(-0.002), 3_000);
        assert_eq!(
            t.source,
            ForceSource::Model {
                seq: 5,
                age_ns: 2_000
            }
        );
        assert!((t.force[2] - 0.8).abs() < 1e-12, "{:?}", t.force);
        // The answer's 5 ms is tighter than the client's 10 ms.
        assert_eq!(
            latest.render(&pose_at(0.0), 1_000 + 5_000_000).source,
            ForceSource::Model {
                seq: 5,
                age_ns: 5_000_000
            }
        );
        let old = latest.render(&pose_at(0.0), 1_000 + 5_000_001);
        assert_eq!((old.source, old.force), (ForceSource::Stale, [0.0; 3]));
        // And the client's bound when it is the tighter one.
        let mut tight = LatestModel::new(Duration::from_millis(1));
        tight.offer(&answer(1, 0.4), 0);
        assert_eq!(
            tight.render(&pose_at(0.0), 1_000_001).source,
            ForceSource::Stale
        );
    }

    #[test]
    fn a_measured_velocity_enters_the_damping_term() {
        let mut latest = LatestModel::new(Duration::from_millis(10));
        latest.offer(&answer(1, 0.4), 0);
        let pose = ProbePose {
            linear_velocity: [0.0, 0.0, -0.2],
            flags: pose_flags::HAS_VELOCITY,
            ..pose_at(-0.001)
        };
        let t = latest.render(&pose, 0);
        assert!((t.force[2] - 0.6).abs() < 1e-12, "{:?}", t.force);
    }

    #[test]
    fn the_rate_limit_moves_at_most_max_change_towards_the_model() {
        assert_eq!(
            rate_limited([0.0, 0.0, 1.0], [0.0, 0.0, 1.2], 0.5),
            [0.0, 0.0, 1.2]
        );
        let f = rate_limited([0.0, 0.0, 1.0], [0.0, 0.0, 3.0], 0.5);
        assert!((f[2] - 1.5).abs() < 1e-12, "{f:?}");
        let f = rate_limited([0.0, 0.0, 1.0], [0.3, 0.0, 1.4], 0.25);
        assert!(
            (f[0] - 0.15).abs() < 1e-12 && (f[2] - 1.2).abs() < 1e-12,
            "{f:?}"
        );
    }

    #[test]
    fn counts_and_late_answers() {
        let mut counts = TickCounts::default();
        for s in [
            ForceSource::Answered,
            ForceSource::Stale,
            ForceSource::Model { seq: 1, age_ns: 0 },
            ForceSource::Answered,
        ] {
            counts.count(&s);
        }
        assert_eq!(
            counts,
            TickCounts {
                answered: 2,
                model_rendered: 1,
                stale: 1,
                damped: 0
            }
        );
        assert_eq!(
            counts
                .since(&TickCounts {
                    answered: 1,
                    ..TickCounts::default()
                })
                .answered,
            1
        );
        let mut late = LateAnswers::default();
        for seq in 0..(qos::FORCE_BUFFER as u64 + 2) {
            late.push(seq, [seq as f64; 3]);
        }
        let seqs: Vec<u64> = late.iter().map(|e| e.0).collect();
        assert_eq!(seqs, (2..qos::FORCE_BUFFER as u64 + 2).collect::<Vec<_>>());
    }
}
