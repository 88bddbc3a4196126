//! Probe scripts for `sphaptic-probe`: a start point and a list of segments
//! (minimum-jerk moves, holds, sine strokes, timed waypoints through a
//! Catmull-Rom spline), read from TOML or taken from a preset.
//!
//! ```toml
//! start = [0.0, 0.0, 0.05]
//! [[segment]]
//! kind = "move"            # minimum-jerk move
//! to = [0.0, 0.0, -0.02]
//! duration = 1.5
//! [[segment]]
//! kind = "hold"
//! duration = 1.0
//! [[segment]]
//! kind = "sine"            # offset a_i sin(2π f t + φ_i) − a_i sin φ_i per axis
//! amplitude = [0.02, 0.02, 0.0]
//! phase = [0.0, 1.5708, 0.0]
//! frequency = 0.5
//! duration = 4.0
//! [[segment]]
//! kind = "waypoints"       # [t, x, y, z] rows, t relative to the segment start
//! points = [[0.5, 0.0, 0.0, 0.0], [1.0, 0.01, 0.0, 0.01]]
//! ```
//! Positions are relative to an origin given at run time (`--origin`), so
//! one script works for any scene.

use crate::HapticDevice;
use serde::Deserialize;
use sphaptic_proto::{ProbePose, pose_flags};

/// One part of a script.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Segment {
    /// Minimum-jerk move from the current point to `to` (m) over `duration` (s).
    Move {
        /// Destination (m).
        to: [f64; 3],
        /// Duration (s).
        duration: f64,
    },
    /// Stay put for `duration` (s).
    Hold {
        /// Duration (s).
        duration: f64,
    },
    /// Sine stroke around the current point, per axis
    /// `a_i (sin(2π f t + φ_i) − sin φ_i)`, starting continuously.
    Sine {
        /// Amplitude per axis (m).
        amplitude: [f64; 3],
        /// Phase per axis (rad). Default zero.
        #[serde(default)]
        phase: [f64; 3],
        /// Frequency (Hz).
        frequency: f64,
        /// Duration (s).
        duration: f64,
    },
    /// Passes through `[t, x, y, z]` points (t relative to the segment start,
    /// increasing, positions absolute) on a Catmull-Rom spline that starts and
    /// ends at rest.
    Waypoints {
        /// `[t, x, y, z]` rows.
        points: Vec<[f64; 4]>,
    },
}

/// A probe script.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Script {
    /// Start point (m). Default origin.
    #[serde(default)]
    pub start: [f64; 3],
    /// Segments in order.
    #[serde(default)]
    pub segment: Vec<Segment>,
}

/// Why a script could not be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScriptError {
    /// The TOML does not parse or has unknown keys.
    #[error("script: {0}")]
    Parse(String),
    /// A segment has a non-positive or non-finite duration.
    #[error("segment {index}: duration must be positive and finite")]
    BadDuration {
        /// 0-based segment index.
        index: usize,
    },
    /// Waypoint times are not increasing from a positive first time.
    #[error("segment {index}: waypoint times must increase from a positive first time")]
    BadWaypoints {
        /// 0-based segment index.
        index: usize,
    },
    /// No preset of that name.
    #[error("unknown preset '{0}' (known: dip, stir, plunge)")]
    UnknownPreset(String),
}

/// Names accepted by [`Script::preset`].
pub const PRESETS: &[&str] = &["dip", "stir", "plunge"];

impl Script {
    /// Parses a TOML script.
    pub fn from_toml(text: &str) -> Result<Self, ScriptError> {
        toml::from_str(text).map_err(|e| ScriptError::Parse(e.to_string()))
    }

    /// Built-in scripts relative to a fluid surface at the origin (z up):
    /// `dip` lowers the probe from 5 cm above to 3 cm below the surface,
    /// holds and rises; `stir` circles 2 cm below the surface; `plunge`
    /// pushes 5 cm down in 0.2 s.
    pub fn preset(name: &str) -> Result<Self, ScriptError> {
        use Segment::*;
        let above = [0.0, 0.0, 0.05];
        let segment = match name {
            "dip" => vec![
                Move {
                    to: [0.0, 0.0, -0.03],
                    duration: 1.5,
                },
                Hold { duration: 1.0 },
                Move {
                    to: above,
                    duration: 1.5,
                },
            ],
            "stir" => vec![
                Move {
                    to: [0.0, 0.0, -0.02],
                    duration: 1.0,
                },
                Sine {
                    amplitude: [0.02, 0.02, 0.0],
                    phase: [0.0, std::f64::consts::FRAC_PI_2, 0.0],
                    frequency: 0.5,
                    duration: 4.0,
                },
                Move {
                    to: above,
                    duration: 1.0,
                },
            ],
            "plunge" => vec![
                Move {
                    to: [0.0, 0.0, 0.0],
                    duration: 0.5,
                },
                Move {
                    to: [0.0, 0.0, -0.05],
                    duration: 0.2,
                },
                Hold { duration: 1.0 },
                Move {
                    to: above,
                    duration: 1.0,
                },
            ],
            other => return Err(ScriptError::UnknownPreset(other.to_owned())),
        };
        Ok(Self {
            start: above,
            segment,
        })
    }

    /// Checks the segments and lays them out in time.
    pub fn compile(&self) -> Result<Trajectory, ScriptError> {
        let mut pieces = Vec::with_capacity(self.segment.len());
        let (mut t, mut at) = (0.0, self.start);
        for (index, seg) in self.segment.iter().enumerate() {
            let duration = match seg {
                Segment::Move { duration, .. }
                | Segment::Hold { duration }
                | Segment::Sine { duration, .. } => *duration,
                Segment::Waypoints { points } => {
                    let increasing = points.windows(2).all(|w| w[1][0] > w[0][0]);
                    match points.first() {
                        Some(p) if p[0] > 0.0 && increasing => points[points.len() - 1][0],
                        _ => return Err(ScriptError::BadWaypoints { index }),
                    }
                }
            };
            if !(duration.is_finite() && duration > 0.0) {
                return Err(ScriptError::BadDuration { index });
            }
            let piece = Piece {
                t0: t,
                duration,
                from: at,
                segment: seg.clone(),
            };
            at = piece.position(duration);
            t += duration;
            pieces.push(piece);
        }
        Ok(Trajectory {
            start: self.start,
            pieces,
            end: at,
            duration: t,
        })
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Piece {
    t0: f64,
    duration: f64,
    from: [f64; 3],
    segment: Segment,
}

/// Minimum-jerk blend `10 s³ − 15 s⁴ + 6 s⁵` of `s ∈ [0, 1]`.
fn minimum_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
}

impl Piece {
    /// Position at time `tau` since the piece began.
    fn position(&self, tau: f64) -> [f64; 3] {
        let a = self.from;
        match &self.segment {
            Segment::Move { to, .. } => {
                let s = minimum_jerk(tau / self.duration);
                std::array::from_fn(|i| a[i] + s * (to[i] - a[i]))
            }
            Segment::Hold { .. } => a,
            Segment::Sine {
                amplitude,
                phase,
                frequency,
                ..
            } => {
                let w = std::f64::consts::TAU * frequency;
                std::array::from_fn(|i| {
                    a[i] + amplitude[i] * ((w * tau + phase[i]).sin() - phase[i].sin())
                })
            }
            Segment::Waypoints { points } => catmull_rom(a, points, tau),
        }
    }
}

/// Cubic Hermite through `(0, a)` and the `[t, x, y, z]` points, tangents
/// `(p_{i+1} − p_{i−1}) / (t_{i+1} − t_{i−1})` inside and zero at both ends.
fn catmull_rom(a: [f64; 3], points: &[[f64; 4]], tau: f64) -> [f64; 3] {
    let knot = |i: usize| -> (f64, [f64; 3]) {
        if i == 0 {
            (0.0, a)
        } else {
            let p = points[i - 1];
            (p[0], [p[1], p[2], p[3]])
        }
    };
    let n = points.len() + 1;
    let tangent = |i: usize| -> [f64; 3] {
        if i == 0 || i == n - 1 {
            return [0.0; 3];
        }
        let ((t0, p0), (t1, p1)) = (knot(i - 1), knot(i + 1));
        std::array::from_fn(|k| (p1[k] - p0[k]) / (t1 - t0))
    };
    let tau = tau.clamp(0.0, knot(n - 1).0);
    let i = (1..n).find(|&i| knot(i).0 >= tau).unwrap_or(n - 1) - 1;
    let ((t0, p0), (t1, p1)) = (knot(i), knot(i + 1));
    let (m0, m1) = (tangent(i), tangent(i + 1));
    let h = t1 - t0;
    let s = (tau - t0) / h;
    let (s2, s3) = (s * s, s * s * s);
    let (h00, h10, h01, h11) = (
        2.0 * s3 - 3.0 * s2 + 1.0,
        s3 - 2.0 * s2 + s,
        -2.0 * s3 + 3.0 * s2,
        s3 - s2,
    );
    std::array::from_fn(|k| h00 * p0[k] + h10 * h * m0[k] + h01 * p1[k] + h11 * h * m1[k])
}

/// A compiled script: position as a function of time.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    start: [f64; 3],
    pieces: Vec<Piece>,
    end: [f64; 3],
    duration: f64,
}

impl Trajectory {
    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Position at time `t` (s): the start before 0, the end after the last segment.
    pub fn position(&self, t: f64) -> [f64; 3] {
        if t <= 0.0 {
            return self.start;
        }
        match self.pieces.iter().find(|p| t < p.t0 + p.duration) {
            Some(p) => p.position(t - p.t0),
            None => self.end,
        }
    }

    /// Velocity at time `t` by central difference (m/s).
    pub fn velocity(&self, t: f64) -> [f64; 3] {
        let h = 1e-5;
        let (a, b) = (self.position(t - h), self.position(t + h));
        std::array::from_fn(|i| (b[i] - a[i]) / (2.0 * h))
    }
}

/// A device that follows a trajectory exactly and repeats it, the
/// trajectory's origin at `origin` (m) in the scene: each pose carries the
/// position and the trajectory's velocity ([`pose_flags::HAS_VELOCITY`]);
/// the force the loop writes is kept. The scripted probe and the latency
/// bench drive their strokes with it.
#[derive(Debug, Clone)]
pub struct ScriptedDevice {
    trajectory: Trajectory,
    origin: [f64; 3],
    last_force: [f64; 3],
}

impl ScriptedDevice {
    /// A device at the start of `trajectory`, shifted by `origin` (m).
    pub fn new(trajectory: Trajectory, origin: [f64; 3]) -> Self {
        Self {
            trajectory,
            origin,
            last_force: [0.0; 3],
        }
    }

    /// The last force written to the device (N).
    pub fn last_force(&self) -> [f64; 3] {
        self.last_force
    }
}

impl HapticDevice for ScriptedDevice {
    fn read_pose(&mut self, t: f64) -> ProbePose {
        let t = t % self.trajectory.duration();
        let p = self.trajectory.position(t);
        ProbePose {
            position: std::array::from_fn(|i| p[i] + self.origin[i]),
            linear_velocity: self.trajectory.velocity(t),
            flags: pose_flags::HAS_VELOCITY,
            ..ProbePose::default()
        }
    }

    fn write_force(&mut self, force: [f64; 3], _t: f64) {
        self.last_force = force;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_jerk_move_is_continuous_and_ends_at_rest_on_target() {
        let traj = Script {
            start: [0.0; 3],
            segment: vec![Segment::Move {
                to: [0.0, 0.0, -0.1],
                duration: 1.0,
            }],
        }
        .compile()
        .unwrap();
        assert_eq!(traj.position(1.0), [0.0, 0.0, -0.1]);
        assert!((traj.position(0.5)[2] + 0.05).abs() < 1e-12);
        // Peak speed of a minimum-jerk move is 1.875 d / T.
        assert!((traj.velocity(0.5)[2] + 0.1875).abs() < 1e-6);
        assert!(traj.velocity(0.999_99)[2].abs() < 1e-3);
    }

    #[test]
    fn presets_and_toml_scripts_compile() {
        for name in PRESETS {
            let traj = Script::preset(name).unwrap().compile().unwrap();
            assert!(traj.duration() > 1.0);
            assert_eq!(traj.position(traj.duration() + 1.0), [0.0, 0.0, 0.05]);
        }
        let script = Script::from_toml(
            "start = [0.0, 0.0, 0.0]\n[[segment]]\nkind = \"hold\"\nduration = 0.5\n\
             [[segment]]\nkind = \"sine\"\namplitude = [0.01, 0.0, 0.0]\nfrequency = 2.0\nduration = 0.5\n",
        )
        .unwrap();
        let traj = script.compile().unwrap();
        // Sine stroke: a sin(2π f τ) at τ = 1/8 s is a sin(π/2) = a.
        assert!((traj.position(0.625)[0] - 0.01).abs() < 1e-12);
        assert!(Script::from_toml("bogus = 1").is_err());
        assert!(matches!(
            Script::preset("swim"),
            Err(ScriptError::UnknownPreset(_))
        ));
    }

    #[test]
    fn catmull_rom_passes_through_waypoints_at_their_times() {
        let traj = Script {
            start: [0.0; 3],
            segment: vec![Segment::Waypoints {
                points: vec![
                    [1.0, 1.0, 0.0, 0.0],
                    [2.0, 1.0, 1.0, 0.0],
                    [3.0, 0.0, 1.0, 0.0],
                ],
            }],
        }
        .compile()
        .unwrap();
        for (t, p) in [
            (1.0, [1.0, 0.0, 0.0]),
            (2.0, [1.0, 1.0, 0.0]),
            (3.0, [0.0, 1.0, 0.0]),
        ] {
            let q = traj.position(t - 1e-12);
            assert!((0..3).all(|i| (q[i] - p[i]).abs() < 1e-9), "{t}: {q:?}");
        }
        // Interior tangent at knot 1: (p2 − p0) / (t2 − t0) = (1, 1, 0) / 2.
        let v = traj.velocity(1.0);
        assert!(
            (v[0] - 0.5).abs() < 1e-4 && (v[1] - 0.5).abs() < 1e-4,
            "{v:?}"
        );
    }

    #[test]
    fn invalid_durations_and_waypoints_are_refused() {
        let bad = Script {
            start: [0.0; 3],
            segment: vec![Segment::Hold { duration: 0.0 }],
        };
        assert_eq!(bad.compile(), Err(ScriptError::BadDuration { index: 0 }));
        let bad = Script {
            start: [0.0; 3],
            segment: vec![Segment::Waypoints {
                points: vec![[1.0, 0.0, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0]],
            }],
        };
        assert_eq!(bad.compile(), Err(ScriptError::BadWaypoints { index: 0 }));
    }
}
