//! The haptic probe in the default scene's water (`server/scenes/haptic_default.toml`:
//! DFSPH, 1 cm spacing, a 3 cm sphere held in the pressure solve as
//! boundary particles): held still against Archimedes, `F = ρ0 g V`, and
//! drawn through the water against the direction of the drag; and held
//! through the daemon's proxy, on simulated time, as the device feels it.

use nalgebra::Vector3;
use sphaptic_server::haptics::proxy::Proxy;
use sphaptic_server::offline::study::haptics::{ramp, replay};
use sphaptic_server::runtime::{SceneSimulation, Simulation};
use sphaptic_server::scene;
use sphaptic_server::sim::world::World;

const RHO0: f64 = 1000.0;
const G: f64 = 9.81;

/// Where the probe's centre is held: off the tank's axis and 3 cm below the
/// 8 cm surface, its bottom 2 cm above the floor (not where its shell depth
/// was measured, `sim/probe.rs`'s `PROBE_SHELL_DEPTH`: centred, 3.5 cm deep).
const HELD: Vector3<f32> = Vector3::new(0.03, 0.02, 0.05);

/// The default scene, its water settled for 1 s with the probe parked,
/// then the probe sent to `at` and given 1 s to arrive and calm.
fn probe_in_water(at: Vector3<f32>) -> World<3> {
    let loaded = scene::builtin("haptic_default", &[]).expect("scene loads");
    let mut world = scene::build_world::<3>(&loaded).expect("scene builds");
    run(&mut world, 1.0, |_| {});
    let p = &mut world.probes[0];
    p.active = true;
    p.target = at;
    run(&mut world, 1.0, |_| {});
    world
}

/// Steps `world` for `seconds`, calling `each` after every step.
fn run(world: &mut World<3>, seconds: f64, mut each: impl FnMut(&World<3>)) {
    let end = world.time + seconds;
    while world.time < end {
        world.step_checked().expect("the run stays sound");
        each(world);
    }
}

#[test]
fn held_probe_is_buoyed_by_rho_g_v() {
    let mut world = probe_in_water(HELD);
    let r = f64::from(world.probes[0].radius);
    let weight_displaced = RHO0 * G * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    // The force averaged over 1 s held still (a gauge that averages).
    let (mut impulse, mut span) = (Vector3::<f64>::zeros(), 0.0);
    let mut last = world.time;
    run(&mut world, 1.0, |w| {
        let dt = w.time - last;
        last = w.time;
        impulse += w.probes[0].contact.force.map(f64::from) * dt;
        span += dt;
    });
    assert_archimedes("held 3 cm deep", &(impulse / span), weight_displaced);
}

/// The mean force `f` on a held, fully immersed probe is Archimedes'
/// `ρ0 g V` upwards within 5 %, and less than 5 % of it sideways.
fn assert_archimedes(what: &str, f: &Vector3<f64>, weight_displaced: f64) {
    println!(
        "{what}: F = ({:.4}, {:.4}, {:.4}) N, ρ0 g V = {weight_displaced:.4} N",
        f.x, f.y, f.z
    );
    let err = (f.z - weight_displaced).abs() / weight_displaced;
    assert!(
        err < 0.05,
        "{what}: buoyancy {:.4} N is {:.1} % off ρ0 g V = {weight_displaced:.4} N",
        f.z,
        100.0 * err
    );
    assert!(
        f.xy().norm() < 0.05 * weight_displaced,
        "{what}: pushed sideways by {:.4} N",
        f.xy().norm()
    );
}

#[test]
fn probe_drawn_through_the_water_feels_drag_against_its_motion() {
    // 6 cm along +x at 6 cm/s (the `stir` preset's speed) through the
    // middle of the tank, 3.5 cm deep, and back.
    let mut world = probe_in_water(Vector3::new(-0.03, 0.0, 0.045));
    let mut along = Vec::new();
    for dir in [1.0f32, -1.0] {
        let (mut opposing, mut samples, mut impulse) = (0usize, 0usize, 0.0);
        let end = world.time + 1.0;
        while world.time < end {
            world.probes[0].target.x += dir * 0.06 * world.dt as f32;
            let dt = world.step_checked().expect("the run stays sound");
            let fx = f64::from(world.probes[0].contact.force.x);
            impulse += fx * dt;
            samples += 1;
            opposing += usize::from(fx * f64::from(dir) < 0.0);
        }
        along.push((dir, impulse, opposing as f64 / samples as f64));
    }
    for (dir, mean, share) in &along {
        println!(
            "moving {:+}x: mean horizontal force {mean:+.4} N, opposing the motion in {:.0} % of steps",
            dir,
            100.0 * share
        );
        assert!(
            mean * f64::from(*dir) < 0.0,
            "the mean drag {mean:+.4} N does not oppose the motion"
        );
        // The small tank sloshes (its longest wave, 2 × 20 cm at
        // sqrt(g · 8 cm) = 0.9 m/s, has a period of 0.45 s) and swings the
        // force by ±0.2 N about its mean, so not every step opposes.
        assert!(
            *share > 0.6,
            "drag opposes the motion in only {:.0} % of steps",
            100.0 * share
        );
    }
}

/// The daemon's two halves without IPC: its [`SceneSimulation`] and
/// [`Proxy`] stepped in one thread on simulated time by the study's
/// [`replay`] (the solver stepped until it reaches each 1 kHz haptic tick,
/// its contact model handed to the proxy, the proxy's state sent back as
/// the probe's target), so that what the device feels is measured free of
/// how fast the machine is. The
/// device is lowered from the probe's rest position to [`HELD`] in 1 s
/// (a smooth step) and held there; the device force averaged over the
/// last second of a 2 s hold.
#[test]
fn held_through_the_proxy_the_device_feels_rho_g_v() {
    let loaded = scene::builtin("haptic_default", &[]).expect("scene loads");
    let mut sim = SceneSimulation::new(loaded.clone()).expect("scene builds");
    let haptics = &loaded.scene.haptics;
    let mut proxy = Proxy::new(haptics, haptics.profile().expect("a known device"));
    let r = loaded.scene.probe.as_ref().expect("a probe").radius;
    let weight_displaced = RHO0 * G * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let rest = sim.world().probes[0].position.map(f64::from);
    let held = HELD.map(f64::from);
    // Lowered over 1 s by the study's smooth step, then held.
    let device = |t: f64| {
        let (s, ds) = ramp(t);
        (rest + (held - rest) * s, (held - rest) * ds)
    };
    proxy.reset(rest);
    let forces = replay(&mut sim, &mut proxy, device, 3000, 1e-3, 1);
    let last_second = &forces[2000..];
    let mean = last_second.iter().sum::<Vector3<f64>>() / last_second.len() as f64;
    assert!(sim.diverged().is_none(), "{:?}", sim.diverged());
    assert_archimedes(
        "held 3 cm deep through the proxy, the device",
        &mean,
        weight_displaced,
    );
}
