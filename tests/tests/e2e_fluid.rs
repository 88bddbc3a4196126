//! End to end against the real daemon serving the default haptic scene (a
//! spherical probe of radius 3 cm above a DFSPH tank of water whose surface
//! is at z = 0.08 m): a dipped probe feels an upward force that grows with
//! depth (Archimedes' ρ g V when fully immersed), and a probe moved through
//! the water feels drag opposing its motion. The scripts run on the
//! server's simulated clock ([`OnSimClock`]), so that a solver behind real
//! time measures the same experiment, slower.

use std::cell::Cell;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use sphaptic_client::script::{Script, Segment, Trajectory};
use sphaptic_client::{DeviceLoop, HapticDevice, ProbePose};
use sphaptic_tests::{ServerProcess, unique_name, within, workspace_bin};

const SURFACE_Z: f64 = 0.08;
const RADIUS: f64 = 0.03;
const ABOVE: [f64; 3] = [0.0, 0.0, 0.14];
/// Simulated time at which the drag test's sine stroke starts (s).
const SINE_START: f64 = 1.3;

/// One answered tick: (script time, script position, script velocity,
/// force), the script's time being the server's simulated time since the
/// first answer.
type Sample = (f64, [f64; 3], [f64; 3], [f64; 3]);

/// A device following a trajectory on the server's simulated clock: the
/// pose at tick `t` is the script's at the simulated time of the newest
/// answer (`ContactForce::sim_time`) since the first. A server behind real
/// time then runs the same experiment in slow motion instead of seeing
/// the probe arrive, in its own time, several times faster than scripted
/// and measuring within the surge (served at a real-time factor of 0.07,
/// the wall-clock script felt 2.0 ρgV where this one feels 1.1); at real
/// time the two clocks agree. The pose carries no velocity, so the server
/// differentiates the positions on its own clock.
struct OnSimClock {
    trajectory: Trajectory,
    /// Script time of the newest answer, shared with the tick callback.
    now: Rc<Cell<f64>>,
}

impl HapticDevice for OnSimClock {
    fn read_pose(&mut self, _t: f64) -> ProbePose {
        ProbePose {
            position: self.trajectory.position(self.now.get()),
            ..ProbePose::default()
        }
    }

    fn write_force(&mut self, _force: [f64; 3], _t: f64) {}
}

/// The tests of this file take turns: two real-time servers at once on a
/// 2-core machine each fall to about half of real time.
static ONE_SERVER_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Wall time a script may take (s): its simulated duration at a
/// real-time factor of a fifth.
const SLOWEST: f64 = 5.0;

fn server() -> ServerProcess {
    let exe = workspace_bin("sphaptic-server");
    ServerProcess::spawn(
        exe.to_str().unwrap(),
        &["serve"],
        &unique_name("fluid"),
        None,
        Duration::from_secs(20),
    )
}

/// Runs `segments` from `ABOVE` at 1 kHz on the simulated clock
/// ([`OnSimClock`]) until the script's end; one [`Sample`] per answered
/// tick. Fails, naming the real-time factor, if the solver is too slow
/// to finish within [`SLOWEST`] times the script.
fn run(server: &ServerProcess, segments: Vec<Segment>) -> Vec<Sample> {
    let trajectory = Script {
        start: ABOVE,
        segment: segments,
    }
    .compile()
    .unwrap();
    let length = trajectory.duration();
    let now = Rc::new(Cell::new(0.0));
    let mut device = OnSimClock {
        trajectory: trajectory.clone(),
        now: now.clone(),
    };
    let mut client = server.client_builder(0).connect().unwrap();
    let mut log = vec![];
    let mut first: Option<f64> = None;
    let done = AtomicBool::new(false);
    let stats = DeviceLoop::new(1000.0)
        .deadline(Duration::from_millis(5))
        .run_until(
            &mut client,
            &mut device,
            Some(Duration::from_secs_f64(SLOWEST * length)),
            &done,
            |tick| {
                let Some(f) = tick.answer else { return };
                let t = f.sim_time - *first.get_or_insert(f.sim_time);
                now.set(t);
                log.push((t, trajectory.position(t), trajectory.velocity(t), f.force));
                if t >= length {
                    done.store(true, Ordering::Release);
                }
            },
        )
        .unwrap();
    assert!(
        stats.stopped,
        "the solver covered {:.2} s of the {length:.1} s script in {:.0} s of wall time \
         (real-time factor {:.2}): this machine cannot run the default scene near real time",
        now.get(),
        SLOWEST * length,
        now.get() / (SLOWEST * length)
    );
    log
}

fn mean_fz(log: &[Sample], from: f64, to: f64) -> f64 {
    let window: Vec<f64> = log
        .iter()
        .filter(|s| s.0 >= from && s.0 < to)
        .map(|s| s.3[2])
        .collect();
    assert!(window.len() > 100, "too few answers in [{from}, {to})");
    window.iter().sum::<f64>() / window.len() as f64
}

#[test]
fn dipped_probe_feels_upward_force_growing_with_depth() {
    let _turn = ONE_SERVER_AT_A_TIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    within(Duration::from_secs(90), || {
        let server = server();
        let hold = |z: f64| {
            [
                Segment::Move {
                    to: [0.0, 0.0, z],
                    duration: 0.6,
                },
                Segment::Hold { duration: 2.0 },
            ]
        };
        // Hold above, half immersed (centre on the surface), fully immersed.
        let segments = [
            hold(ABOVE[2]),
            hold(SURFACE_Z),
            hold(SURFACE_Z - 1.5 * RADIUS),
        ]
        .concat();
        let log = run(&server, segments);
        // Average over the last 1.2 s of each hold (phase starts 0, 2.6,
        // 5.2 s of simulated time): over the tank's slosh (period 0.45 s)
        // after the entry.
        let above = mean_fz(&log, 1.4, 2.6);
        let half = mean_fz(&log, 4.0, 5.2);
        let full = mean_fz(&log, 6.6, 7.8);
        let buoyancy = 1000.0 * 9.81 * 4.0 / 3.0 * std::f64::consts::PI * RADIUS.powi(3);
        eprintln!("fz above {above:.4} N, half {half:.4} N, full {full:.4} N, ρgV {buoyancy:.4} N");
        assert!(above.abs() < 0.01, "no force in the air: {above}");
        // Archimedes: half immersed ρgV/2, fully ρgV. Replayed offline
        // through the same proxy on the simulated clock (the daemon's
        // `SceneSimulation` and `Proxy` stepped in one thread, as
        // `physics_probe::held_through_the_proxy_the_device_feels_rho_g_v`
        // does), this script gave 0.50 N (−10 %: the surface sits below the lattice's
        // top, README "Fluid methods") and 1.20 N (+8 %: the probe's bottom
        // is 5 mm, half a spacing, above the floor). Served with the
        // solver at a real-time factor of 0.2-0.4 (a loaded machine), half
        // immersed still gave 0.49 N but fully immersed 1.61 N: the
        // proxy's own motion runs on the wall clock, so behind real time
        // it reaches the solver sped up by the inverse of that factor, and
        // the compression-only pressure solve rectifies it in the half
        // spacing under the probe. So the half hold is held to Archimedes
        // and the full one to growing with depth below a bound.
        let half_error = half / (0.5 * buoyancy) - 1.0;
        assert!(
            half_error.abs() < 0.25,
            "half immersed {half:.4} N is {:+.0} % off ρgV/2",
            100.0 * half_error
        );
        assert!(
            full > 1.2 * half,
            "deeper pushes harder: {half} then {full}"
        );
        assert!(full < 2.0 * buoyancy, "{full} vs ρgV {buoyancy}");
    });
}

#[test]
fn probe_moved_through_water_feels_drag_opposing_motion() {
    let _turn = ONE_SERVER_AT_A_TIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    within(Duration::from_secs(90), || {
        let server = server();
        let depth = SURFACE_Z - 1.5 * RADIUS;
        let segments = vec![
            Segment::Move {
                to: [0.0, 0.0, depth],
                duration: 0.8,
            },
            Segment::Hold {
                duration: SINE_START - 0.8,
            },
            // ±15 mm at 1 Hz: peak speed 9.4 cm/s.
            Segment::Sine {
                amplitude: [0.015, 0.0, 0.0],
                phase: [0.0; 3],
                frequency: 1.0,
                duration: 3.0,
            },
        ];
        let log = run(&server, segments);
        // To first order the water's force on the stroke x = A sin ωτ is
        // F = −c v − m a + slosh: the drag in phase with the velocity, the
        // added mass with the acceleration a = −ω² x (a quarter period off
        // the velocity, so that on its own it opposes the motion in half
        // the samples) and the tank's slosh (period 0.45 s, ±0.2 N, README
        // "Fluid methods"). Projected on a whole period they separate:
        // c = −∫F v / ∫v². The drag is at least Stokes' 6πμRv of the scene's
        // laminar viscosity (ν = 1e-3 m²/s, μ = ρν = 1 Pa·s; the Reynolds
        // number 2Rv/ν is below 6): inertia and the floor half a spacing
        // under the probe only add to it.
        let omega = 2.0 * std::f64::consts::PI;
        let stokes = 6.0 * std::f64::consts::PI * 1000.0 * 1e-3 * RADIUS;
        let drag: Vec<f64> = (0..3)
            .map(|period| {
                let from = SINE_START + period as f64;
                let (fv, vv) = log
                    .iter()
                    .filter(|s| s.0 >= from && s.0 < from + 1.0)
                    .fold((0.0, 0.0), |(fv, vv), s| {
                        (fv + s.3[0] * s.2[0], vv + s.2[0] * s.2[0])
                    });
                -fv / vv
            })
            .collect();
        let added_mass = {
            let (fa, aa) =
                log.iter()
                    .filter(|s| s.0 >= SINE_START)
                    .fold((0.0, 0.0), |(fa, aa), s| {
                        let a = -omega * omega * s.1[0];
                        (fa + s.3[0] * a, aa + a * a)
                    });
            -fa / aa
        };
        let opposed = log
            .iter()
            .filter(|s| s.0 >= SINE_START && s.3[0] * s.2[0] < 0.0)
            .count() as f64
            / log.iter().filter(|s| s.0 >= SINE_START).count() as f64;
        eprintln!(
            "drag coefficient per period {drag:.3?} N·s/m (Stokes 6πμR {stokes:.3}), \
             added mass {added_mass:.4} kg (½ρV {:.4}), force opposing the motion in {:.0} % of \
             the samples",
            0.5 * 1000.0 * 4.0 / 3.0 * std::f64::consts::PI * RADIUS.powi(3),
            100.0 * opposed
        );
        for (period, c) in drag.iter().enumerate() {
            assert!(
                *c > stokes,
                "period {period}: drag coefficient {c:.3} N·s/m below Stokes' {stokes:.3}"
            );
        }
    });
}
