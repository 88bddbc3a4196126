//! Runs that diverge are stopped with a reason: the world's guard
//! (`server/src/sim/guard.rs`) on states injected into a real scene's world;
//! `simulate` of a scene whose time step collapses at run time exits with
//! the reason within seconds and keeps its frames; and a daemon whose
//! simulation diverges serves zero force with the `DIVERGED` flags until a
//! reset brings it back.

use std::process::Command;
use std::time::{Duration, Instant};

use sphaptic_client::{ControlCommand, ControlRequest, ProbePose, force_flags};
use sphaptic_proto::{control_status, status_flags};
use sphaptic_server::scene::{AnyWorld, build, builtin};
use sphaptic_server::sim::guard::Divergence;
use sphaptic_server::sim::world::World;
use sphaptic_tests::{ServerProcess, unique_name, within, workspace_bin};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");

fn dam_break_2d() -> World<2> {
    let loaded = builtin("dam_break_2d", &[]).unwrap();
    match build(&loaded).unwrap() {
        AnyWorld::Two(w) => w,
        AnyWorld::Three(_) => unreachable!("dam_break_2d is 2D"),
    }
}

#[test]
fn the_guard_names_a_non_finite_particle() {
    let mut world = dam_break_2d();
    world.step();
    assert!(
        world.diverged().is_none(),
        "a sound start: {:?}",
        world.diverged()
    );
    world.fluid.as_mut().unwrap().particles.velocities[100].x = f32::NAN;
    let Err(d) = world.step_checked() else {
        panic!("a NaN velocity went unnoticed");
    };
    assert!(
        matches!(d, Divergence::NonFinite { .. }),
        "{d:?} should be a non-finite state"
    );
    let message = d.to_string();
    assert!(message.contains("non-finite"), "{message}");
    assert!(message.contains("t = "), "{message}");
}

#[test]
fn the_guard_names_a_particle_faster_than_sound() {
    let mut world = dam_break_2d();
    world.step();
    // Twice the scene's sound speed (sqrt(2 g H)·10 = 19.8 m/s), in the tank.
    world.fluid.as_mut().unwrap().particles.velocities[100].y = 40.0;
    let Err(Divergence::Runaway { speed, limit, .. }) = world.step_checked() else {
        panic!("a particle at twice the sound speed went unnoticed");
    };
    assert!(
        speed > limit && (19.0..21.0).contains(&limit),
        "{speed} vs {limit}"
    );
}

/// Energy created from nothing: 50 steps into the 2D dam break (compliant
/// tank), every particle is given an extra 1 m/s upwards, kinetic energy
/// `½ M (1 m/s)²` that no wall, probe or drive put in, about half the
/// column's releasable energy `M g H/2` (H = 0.2 m) and far below the speed
/// bound (the sound speed, 19.8 m/s). The guard's energy account stops the
/// run at the next step with `EnergyGrowth`, naming the time, the energy
/// against its budget and the keys; the same run without the kick goes on
/// for another 200 steps without tripping.
#[test]
fn the_guard_stops_a_run_whose_energy_grows_beyond_the_work_put_in() {
    let run = |kick: f32| {
        let loaded = builtin("dam_break_2d", &["walls.0.model=\"compliant\"".to_string()]).unwrap();
        let AnyWorld::Two(mut world) = build(&loaded).unwrap() else {
            unreachable!("dam_break_2d is 2D")
        };
        for _ in 0..50 {
            world.step_checked().expect("a sound start");
        }
        for v in &mut world.fluid.as_mut().unwrap().particles.velocities {
            v.y += kick;
        }
        let kicked_at = world.time;
        for _ in 0..200 {
            if let Err(d) = world.step_checked() {
                return (Some(d), kicked_at);
            }
        }
        (None, kicked_at)
    };
    let (healthy, _) = run(0.0);
    assert!(healthy.is_none(), "{healthy:?}");
    let (Some(d), kicked_at) = run(1.0) else {
        panic!("energy created from nothing went unnoticed");
    };
    println!("{d}");
    let Divergence::EnergyGrowth {
        time,
        step,
        energy,
        budget,
        initial,
        work,
        fluid_kinetic,
        ..
    } = d
    else {
        panic!("{d:?} should be energy growth");
    };
    assert_eq!(step, 51, "caught at the step after the kick (t = {time})");
    assert!(time > kicked_at, "t = {time}");
    assert!(
        energy > budget && budget > initial + work,
        "{energy} vs {budget}"
    );
    assert!(fluid_kinetic > 0.0);
    let message = d.to_string();
    assert!(message.contains("t = "), "{message}");
    assert!(message.contains("rose above its budget"), "{message}");
    assert!(message.contains("walls.*.mu_k"), "{message}");
}

fn floating_ball() -> World<3> {
    let loaded = builtin("floating_ball", &[]).unwrap();
    match build(&loaded).unwrap() {
        AnyWorld::Three(w) => w,
        AnyWorld::Two(_) => unreachable!("floating_ball is 3D"),
    }
}

#[test]
fn the_guard_names_a_particle_inside_a_body() {
    let mut world = floating_ball();
    for _ in 0..3 {
        world.step();
    }
    assert!(world.diverged().is_none(), "{:?}", world.diverged());
    // 1 cm from the centre of the 4 cm ball: 3 cm inside its surface.
    let centre = world.bodies[0].centre();
    world.fluid.as_mut().unwrap().particles.positions[10] = centre + nalgebra::Vector3::x() * 0.01;
    let Err(d) = world.step_checked() else {
        panic!("a particle inside the ball went unnoticed");
    };
    let Divergence::InsideBody {
        ref body,
        index,
        depth,
        tolerance,
        ..
    } = d
    else {
        panic!("{d:?} should be a particle inside a body");
    };
    assert_eq!((body.as_str(), index), ("ball", 0));
    assert!((0.025..0.035).contains(&depth), "depth {depth}");
    assert!((tolerance - 0.0125).abs() < 1e-6, "tolerance {tolerance}");
    let message = d.to_string();
    assert!(message.contains("inside body `ball`"), "{message}");
    assert!(message.contains("bodies.0.k_s"), "{message}");
}

#[test]
fn the_guard_names_a_particle_behind_a_wall() {
    let mut world = floating_ball();
    world.step();
    assert!(world.diverged().is_none(), "{:?}", world.diverged());
    // 1.5 cm under the tank's floor (tolerance: two contact distances,
    // 1.25 cm), under the middle of the tank.
    world.fluid.as_mut().unwrap().particles.positions[10] =
        nalgebra::Vector3::new(0.1, 0.05, -0.015);
    let Err(d) = world.step_checked() else {
        panic!("a particle behind the floor went unnoticed");
    };
    let Divergence::BehindWall {
        ref wall,
        index,
        depth,
        ..
    } = d
    else {
        panic!("{d:?} should be a particle behind a wall");
    };
    assert_eq!((wall.as_str(), index), ("tank", 0));
    assert!((0.0125..0.016).contains(&depth), "depth {depth}");
    let message = d.to_string();
    assert!(message.contains("behind wall `tank`"), "{message}");
    assert!(message.contains("walls.0.k_s"), "{message}");
}

#[test]
fn simulate_of_a_collapsing_step_stops_with_the_reason_and_keeps_its_frames() {
    within(Duration::from_secs(120), || {
        let out = std::env::temp_dir().join(unique_name("collapse"));
        let started = Instant::now();
        // The step is about 3.5e-5 s at rest; the dam break's surge raises
        // the signal speed and the step falls below 3e-5 s near t = 0.08 s.
        let run = Command::new(workspace_bin("sphaptic-server"))
            .args(["simulate", "dam_break_2d", "--end", "0.5"])
            .args(["--set", "solver.dt_min=3e-5", "--frame-rate", "100"])
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "simulate succeeded:\n{stderr}");
        assert!(
            stderr.contains("time step collapsed") && stderr.contains("solver.dt_min"),
            "{stderr}"
        );
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "took {:?}",
            started.elapsed()
        );
        let pvd = std::fs::read_to_string(out.join("dam_break_2d.pvd")).unwrap();
        assert!(pvd.matches("fluid_").count() >= 3, "{pvd}");
        std::fs::remove_dir_all(out).unwrap();
    });
}

fn at(z: f64) -> ProbePose {
    ProbePose {
        position: [0.0, 0.0, z],
        ..ProbePose::default()
    }
}

#[test]
fn a_diverged_daemon_serves_zero_force_until_a_reset() {
    within(Duration::from_secs(60), || {
        let server = ServerProcess::spawn(
            FIXTURE,
            &[
                "--stiffness",
                "500",
                "--damping",
                "0",
                "--diverge-at",
                "3.0",
            ],
            &unique_name("diverge"),
            Some(&unique_name("sphd")),
            Duration::from_secs(10),
        );
        let mut client = server.client_builder(0).connect().unwrap();
        let deadline = Duration::from_millis(50);
        // 1 cm into the wall at 1 kHz: a push until the fixture diverges at
        // 3 s of sim time, then zero force flagged DIVERGED. (After the
        // reset it diverges again 3 s later: the status checked below must
        // come before that, and on a loaded machine a status can take more
        // than a second; at 1 s it did not always.)
        let (mut pushed, mut flagged_zero) = (false, false);
        let until = Instant::now() + Duration::from_secs(10);
        while Instant::now() < until && !flagged_zero {
            let f = client.exchange(at(-0.01), deadline).unwrap();
            let diverged = f.flags & force_flags::DIVERGED != 0;
            pushed |= !diverged && f.force[2] > 1.0;
            flagged_zero = diverged && f.force.iter().all(|c| c.abs() < 1e-3);
            std::thread::sleep(Duration::from_millis(1));
        }
        assert!(pushed, "the wall pushed before diverging");
        assert!(flagged_zero, "zero force flagged DIVERGED within 10 s");
        let status = client.fresh_status(Duration::from_secs(3)).unwrap();
        assert!(
            status.flags & status_flags::DIVERGED != 0,
            "{:?}",
            status.flags
        );
        let reply = client
            .control(
                ControlRequest::new(ControlCommand::Reset),
                Duration::from_secs(3),
            )
            .unwrap();
        assert_eq!(reply.status, control_status::OK, "{}", reply.message_str());
        let mut back = None;
        for _ in 0..500 {
            let f = client.exchange(at(-0.01), deadline).unwrap();
            if f.flags & force_flags::DIVERGED == 0 && f.force[2] > 1.0 {
                back = Some(f);
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        assert!(back.is_some(), "the reset brought the push back");
        let status = client.fresh_status(Duration::from_secs(3)).unwrap();
        assert_eq!(
            status.flags & status_flags::DIVERGED,
            0,
            "still diverged at {:.2} s of sim time after the reset",
            status.sim_time
        );
    });
}
