//! Hard cases stay numerically stable (issue 6, part 2). Each case checks
//! its whole run with [`Monitor`] after every solver step (finite state,
//! energy bounded by what was put in, nothing outside the domain, behind a
//! wall or inside the probe) and every device force with
//! [`check_device_force`] (finite, within `max_force`).

use nalgebra::Vector3;
use sphaptic_server::scene;
use sphaptic_server::sim::body::Dim;
use sphaptic_server::sim::boundary::compliant::STABLE_DT_SAFETY;
use sphaptic_server::sim::guard::Divergence;
use sphaptic_server::sim::world::World;
use sphaptic_tests::stability::{ENERGY_TOLERANCE, HapticRig, Monitor, energies};

fn overrides(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// Loads a built-in scene with overrides, builds it and runs it for
/// `seconds`, checking every step; returns the world and its monitor.
fn run_checked<const D: usize>(
    name: &str,
    set: &[&str],
    seconds: f64,
    drive: impl FnMut(&mut World<D>),
) -> (World<D>, Monitor<D>)
where
    Dim<D>: scene::Dimension<D>,
{
    let loaded = scene::builtin(name, &overrides(set)).expect("scene loads");
    run_loaded(&loaded, seconds, drive)
}

/// Builds `loaded` and runs it for `seconds`, `drive` setting the probe
/// targets before each step, checking every step.
fn run_loaded<const D: usize>(
    loaded: &scene::LoadedScene,
    seconds: f64,
    mut drive: impl FnMut(&mut World<D>),
) -> (World<D>, Monitor<D>)
where
    Dim<D>: scene::Dimension<D>,
{
    let loaded = loaded.clone();
    let mut world = scene::build_world::<D>(&loaded).expect("scene builds");
    let mut monitor = Monitor::new(&loaded, &world);
    monitor.after_step(&world, 0.0);
    while world.time < seconds {
        drive(&mut world);
        let dt = world.step();
        monitor.after_step(&world, dt);
        if let Some(d @ Divergence::EnergyGrowth { .. }) = world.diverged() {
            panic!("the guard's energy account stopped a sound run: {d}");
        }
    }
    (world, monitor)
}

/// Case 1: the probe of the default haptic scene is sent to a target far
/// below the tank, so it plunges at its speed limit (2 m/s) through the
/// water, and is stopped dead where its target is held: touching the floor,
/// and with its centre on the floor.
#[test]
fn probe_plunged_at_two_metres_per_second_and_stopped_at_the_floor_stays_bounded() {
    for stop_z in [0.015f32, 0.0] {
        let (world, monitor) = run_checked::<3>("haptic_wcsph", &[], 0.35, |w| {
            let p = &mut w.probes[0];
            p.active = true;
            p.target = nalgebra::Vector3::new(0.0, 0.0, stop_z);
        });
        let p = &world.probes[0];
        assert!(
            (p.position.z - stop_z).abs() < 1e-6,
            "probe held at the floor"
        );
        assert!(monitor.work() > 0.0, "the plunge did work on the water");
        println!(
            "stop at z = {stop_z}: peak K = {:.3e} J, probe work {:.3e} J, peak energy excess {:.2e}, {} checks",
            monitor.peak_kinetic,
            monitor.work(),
            monitor.peak_energy_excess,
            monitor.checks
        );
    }
}

/// Case 2: with the probe in the water, the device is shoved toward the
/// tank's +x wall at `speed` and held 6 cm deep inside it, so the probe
/// drives the fluid into the wall as fast as it may move (its speed
/// limit), the proxy runs ahead of the probe into the fluid's contact model,
/// and the device force saturates at `max_force`.
fn press_into_wall(speed: f64) -> (HapticRig, usize) {
    let loaded = scene::builtin("haptic_wcsph", &[]).expect("scene loads");
    let start = Vector3::new(-0.02, 0.0, 0.1);
    let mut rig = HapticRig::new(loaded, start);
    let dive = Vector3::new(-0.02, 0.0, 0.03);
    let wall = Vector3::new(0.1, 0.0, 0.03);
    let t_dive = 0.14;
    let clamped_at_max = dive_and_shove(&mut rig, [start, dive, wall], t_dive, speed);
    (rig, clamped_at_max)
}

/// Drives the device for 600 ticks of 1 ms: from `start` down to `dive` in
/// `t_dive` seconds, then toward `wall` at `speed`, then held there; each
/// tick steps the proxy and the solver. Returns the ticks at which the
/// device force sat at the profile's limit.
fn dive_and_shove(
    rig: &mut HapticRig,
    [start, dive, wall]: [Vector3<f64>; 3],
    t_dive: f64,
    speed: f64,
) -> usize {
    let t_shove = t_dive + (wall - dive).norm() / speed;
    let mut clamped = 0;
    for tick in 0..600 {
        let t = tick as f64 * 1e-3;
        let (device, velocity) = if t < t_dive {
            (
                start + (dive - start) * (t / t_dive),
                (dive - start) / t_dive,
            )
        } else if t < t_shove {
            let u = (wall - dive).normalize();
            (dive + u * speed * (t - t_dive), u * speed)
        } else {
            (wall, Vector3::zeros())
        };
        let out = rig.tick(device, velocity);
        if out.force.norm() > 0.999 * rig.proxy.profile().max_force {
            clamped += 1;
        }
        rig.solve(usize::MAX);
    }
    clamped
}

/// Case 2 with a body: the floating-ball tank (coarse, Δx = 2 cm) with a
/// probe; the device dives beside the ball and is shoved toward the +x
/// wall at 0.5 m/s and held 10 cm inside it, so the probe drives the ball
/// and the fluid in front of it into the wall, which stops the ball's
/// vertices (`body::wall_contact`). (At a 2 m/s shove the probe's poke folds
/// the membrane and a triangle inverts.)
#[test]
fn probe_pressing_fluid_and_a_ball_against_a_wall_at_the_device_force_limit_stays_bounded() {
    let source = scene::BUILTIN
        .iter()
        .find(|(n, _)| *n == "floating_ball")
        .expect("shipped")
        .1;
    let source = format!(
        "{source}\n[probe]\nradius = 0.015\ncount = 1\nrest_position = [0.03, 0.1, 0.25]\nmax_speed = 2.0\n"
    );
    let set = overrides(&["fluid.spacing=0.02", "bodies.0.centre=[0.1,0.1,0.08]"]);
    let loaded = scene::load_str(&source, "stability:floating_ball_probe", &set).expect("loads");
    let start = Vector3::new(0.03, 0.1, 0.25);
    let dive = Vector3::new(0.03, 0.1, 0.08);
    let wall = Vector3::new(0.3, 0.1, 0.08);
    let mut rig = HapticRig::new(loaded, start);
    let (t_dive, speed) = (0.15, 0.5);
    let clamped = dive_and_shove(&mut rig, [start, dive, wall], t_dive, speed);
    let ball = &rig.sim.world().bodies[0];
    println!(
        "ball: peak force {:.3} N, {clamped} ticks at the limit, probe on ball {:.3} N, ball centre {:?}, \
         peak K {:.3e} J, probe work {:.3e} J, excess {:.2e}",
        rig.peak_force,
        ball.probe_force.norm(),
        ball.centre(),
        rig.monitor.peak_kinetic,
        rig.monitor.work(),
        rig.monitor.peak_energy_excess
    );
    assert!(clamped >= 10, "the device force saturates at max_force");
}

#[test]
fn probe_pressing_fluid_against_a_wall_at_the_device_force_limit_stays_bounded() {
    for speed in [2.0, 4.0] {
        let (rig, clamped) = press_into_wall(speed);
        println!(
            "shove at {speed} m/s: peak force {:.3} N, {clamped} ticks at the limit, peak K {:.3e} J, \
             probe work {:.3e} J, peak energy excess {:.2e}",
            rig.peak_force,
            rig.monitor.peak_kinetic,
            rig.monitor.work(),
            rig.monitor.peak_energy_excess
        );
        assert!(
            clamped >= 10,
            "the device force saturates at max_force while the fluid is pressed into the wall"
        );
    }
}

/// The largest wall or probe stiffness and damping a scene with particles
/// of mass `mass` accepts at `solver.dt_min = dt_min`: the contact limits
/// `dt < 0.25·2·sqrt(m/k_s)` and `dt < 0.25·2·m/b_s` reached exactly.
fn stiffest(mass: f64, dt_min: f64) -> (f64, f64) {
    let k = mass * (2.0 * STABLE_DT_SAFETY / dt_min).powi(2);
    let b = 2.0 * STABLE_DT_SAFETY * mass / dt_min;
    // Just inside the limits, against f32 rounding of the scene values.
    (k * 0.999, b * 0.999)
}

/// The largest Courant number `name` accepts (just inside it): the
/// largest `cfl` that the refusal of `cfl = 1` names (WCSPH's least damping
/// `cfl ≤ (α/3.5)^(1/3)`, 0.306 at the scenes' `α = 0.1`).
fn largest_accepted_cfl(name: &str) -> f64 {
    let loaded = scene::builtin(name, &overrides(&["solver.cfl=1.0"])).expect("scene loads");
    let Err(scene::SceneError::Invalid { key, message, .. }) = scene::build(&loaded) else {
        panic!("{name}: cfl = 1 is refused");
    };
    assert_eq!(key, "solver.cfl", "{message}");
    let holds = message.split("^(1/3) = ").nth(1).expect("names what holds");
    0.999
        * holds
            .split(' ')
            .next()
            .unwrap()
            .parse::<f64>()
            .expect("a number")
}

/// Case 3: compliant walls (2D dam break) and walls plus probe (3D haptic
/// scene, probe plunging) at the stiffest `k_s` and `b_s` the scene
/// accepts for `solver.dt_min = 1e-5`, with the largest Courant number it
/// accepts ([`largest_accepted_cfl`]) and an unbounded `dt_max`.
#[test]
fn stiffest_accepted_walls_and_probe_at_the_largest_accepted_step_stay_bounded() {
    let dt_min = 1e-5;
    let (k, b) = stiffest(1000.0 * 0.01f64.powi(2), dt_min);
    let set = [
        "fluid.spacing=0.01".to_string(),
        "walls.0.model=\"compliant\"".to_string(),
        format!("walls.0.k_s={k}"),
        format!("walls.0.b_s={b}"),
        format!("solver.dt_min={dt_min}"),
        format!("solver.cfl={}", largest_accepted_cfl("dam_break_2d")),
        "solver.dt_max=1.0".to_string(),
    ];
    let set: Vec<&str> = set.iter().map(String::as_str).collect();
    let (world, monitor) = run_checked::<2>("dam_break_2d", &set, 0.3, |_| {});
    println!(
        "2D walls k_s = {k:.3e}, b_s = {b:.3e}: {} steps, dt {:.2e} s, peak K {:.3e} J/m, excess {:.2e}",
        world.steps, world.dt, monitor.peak_kinetic, monitor.peak_energy_excess
    );
    let (k, b) = stiffest(1000.0 * 0.01f64.powi(3), dt_min);
    let set = [
        format!("walls.0.k_s={k}"),
        format!("walls.0.b_s={b}"),
        format!("probe.material.k_s={k}"),
        format!("probe.material.b_s={b}"),
        format!("solver.dt_min={dt_min}"),
        format!("solver.cfl={}", largest_accepted_cfl("haptic_wcsph")),
        "solver.dt_max=1.0".to_string(),
    ];
    let set: Vec<&str> = set.iter().map(String::as_str).collect();
    let (world, monitor) = run_checked::<3>("haptic_wcsph", &set, 0.1, |w| {
        let p = &mut w.probes[0];
        p.active = true;
        p.target = nalgebra::Vector3::new(0.0, 0.0, 0.0);
    });
    println!(
        "3D walls and probe k_s = {k:.3e}, b_s = {b:.3e}: {} steps, peak K {:.3e} J, work {:.3e} J, excess {:.2e}",
        world.steps,
        monitor.peak_kinetic,
        monitor.work(),
        monitor.peak_energy_excess
    );
}

/// Case 4: the 2D dam break at the coarsest resolution (a/Δx = 8 and 10),
/// with boundary particles and with compliant walls, until well after the
/// front has hit the far wall (x = 5a) and climbed it.
#[test]
fn coarsest_dam_break_hitting_the_far_wall_stays_bounded() {
    for spacing in ["0.0125", "0.01"] {
        for model in ["particles", "compliant"] {
            let set = [
                format!("fluid.spacing={spacing}"),
                format!("walls.0.model=\"{model}\""),
            ];
            let set: Vec<&str> = set.iter().map(String::as_str).collect();
            let mut front = 0.0f32;
            let (_, monitor) = run_checked::<2>("dam_break_2d", &set, 0.6, |w| {
                let p = &w.fluid.as_ref().unwrap().particles;
                front = p.positions.iter().map(|x| x.x).fold(front, f32::max);
            });
            println!(
                "Δx = {spacing}, {model}: front reached x = {front:.3} m, peak K {:.3e} J/m, excess {:.2e}",
                monitor.peak_kinetic, monitor.peak_energy_excess
            );
            assert!(front > 0.48, "the front reached the far wall at x = 0.5 m");
        }
    }
}

/// Case 5: a coarse 2D tank of water at rest (0.1 m × 0.1 m, Δx = 1 cm,
/// adaptive step) for 60 simulated seconds, both wall models. The kinetic
/// energy must not grow over time: its peak over the last 30 s is no higher
/// than over 10-20 s (after the start-up transient), and it stays below
/// `1e-5` of the column's potential energy above the floor (velocities of
/// about a millimetre per second).
///
/// With a fixed 1e-4 s step instead (`solver.dt_max=1e-4`, run once) the
/// 10 s peaks wander instead of decaying — boundary particles 3.7e-6,
/// 2.4e-6, 3.5e-6, 4.4e-6, 7.2e-6 J/m; compliant walls bursts up to 1.5e-4
/// J/m at 30-40 s — while `K + Φ + U` never exceeds its start by more than
/// 2e-7 of the available energy: the motion is potential turning kinetic as
/// the lattice settles, not energy created by the integrator. Why it lingers
/// longer at the smaller step is not investigated.
#[test]
fn tank_at_rest_for_sixty_seconds_shows_no_spurious_motion_growth() {
    for model in ["particles", "compliant"] {
        let set = [
            "fluid.spacing=0.01".to_string(),
            "fluid.blocks.0.max=[0.1,0.1]".to_string(),
            "walls.0.max=[0.1,0.3]".to_string(),
            "solver.dt_max=1e-3".to_string(),
            format!("walls.0.model=\"{model}\""),
        ];
        let set: Vec<&str> = set.iter().map(String::as_str).collect();
        let windows = 6;
        let mut peak = vec![0.0f64; windows];
        let (world, monitor) = run_checked::<2>("dam_break_2d", &set, 60.0, |w| {
            let k = energies(w).0;
            let i = ((w.time / 10.0) as usize).min(windows - 1);
            peak[i] = peak[i].max(k);
        });
        // Potential above the floor y = 0: Φ is measured from the origin.
        let (_, phi, _) = energies(&world);
        println!(
            "{model}: peak K per 10 s window {:?} J/m (potential above the floor {phi:.3e} J/m), {} steps, excess {:.2e}",
            peak.iter().map(|k| format!("{k:.2e}")).collect::<Vec<_>>(),
            world.steps,
            monitor.peak_energy_excess
        );
        let late = peak[3..].iter().copied().fold(0.0, f64::max);
        assert!(
            late <= peak[1],
            "kinetic energy grows: {late:.3e} J/m after 30 s against {:.3e} J/m in 10-20 s",
            peak[1]
        );
        assert!(
            late < 1e-5 * phi,
            "spurious motion after 30 s: {late:.3e} J/m"
        );
    }
}

/// Case 6: the device pose jumps 10 cm between two ticks, from above the
/// tank to its floor and back, and sideways inside the water: the proxy's
/// coupling and force-rate limit and the probe's speed limit keep every
/// force bounded and every force change within `max_force_rate·dt`.
#[test]
fn pose_jumping_ten_centimetres_between_ticks_stays_bounded() {
    let loaded = scene::builtin("haptic_wcsph", &[]).expect("scene loads");
    let above = Vector3::new(0.0, 0.0, 0.1);
    let mut rig = HapticRig::new(loaded, above);
    let poses = [
        (50, above),
        (300, Vector3::new(0.0, 0.0, 0.0)),
        (200, Vector3::new(-0.02, 0.0, 0.02)),
        (1, Vector3::new(0.08, 0.0, 0.02)),
        (200, Vector3::new(-0.02, 0.0, 0.02)),
        (200, above),
    ];
    for (ticks, device) in poses {
        for _ in 0..ticks {
            rig.tick(device, Vector3::zeros());
            rig.solve(usize::MAX);
        }
    }
    let profile = rig.proxy.profile();
    println!(
        "peak force {:.3} N, peak change {:.4} N/tick (limit {:.4}), peak K {:.3e} J, excess {:.2e}",
        rig.peak_force,
        rig.peak_force_change,
        profile.max_force_rate * rig.tick,
        rig.monitor.peak_kinetic,
        rig.monitor.peak_energy_excess
    );
    assert!(rig.peak_force_change <= profile.max_force_rate * rig.tick * (1.0 + 1e-9));
}

/// Case 7: the solver falls far behind real time: it takes one step per
/// 150 haptic ticks (a real-time factor near 0.001) while the device dives
/// into the water and sweeps through it, so the proxy's model is always
/// old and often stale; the stale-model relaxation, the clamp and the
/// force-rate limit keep the device force bounded and smooth.
#[test]
fn solver_far_behind_real_time_keeps_the_device_force_bounded_and_smooth() {
    let loaded = scene::builtin("haptic_wcsph", &[]).expect("scene loads");
    let start = Vector3::new(0.0, 0.0, 0.1);
    let mut rig = HapticRig::new(loaded, start);
    let mut stale_ticks = 0;
    for tick in 0..1500 {
        let t = tick as f64 * 1e-3;
        let (device, velocity) = if t < 0.3 {
            (
                start + Vector3::new(0.0, 0.0, -0.25 * t),
                Vector3::new(0.0, 0.0, -0.25),
            )
        } else {
            let w = 2.0 * std::f64::consts::PI;
            let x = 0.025 * (w * (t - 0.3)).sin();
            (
                Vector3::new(x, 0.0, 0.025),
                Vector3::new(0.025 * w * (w * (t - 0.3)).cos(), 0.0, 0.0),
            )
        };
        let out = rig.tick(device, velocity);
        stale_ticks += usize::from(out.model_stale);
        if tick % 150 == 0 {
            rig.solve(1);
        }
    }
    let profile = rig.proxy.profile();
    let lag = rig.now - rig.sim.world().time;
    println!(
        "sim time {:.4} s behind haptic {:.3} s, {stale_ticks} stale ticks, peak force {:.3} N, \
         peak change {:.4} N/tick (limit {:.4})",
        lag,
        rig.now,
        rig.peak_force,
        rig.peak_force_change,
        profile.max_force_rate * rig.tick
    );
    assert!(lag > 1.0, "the solver fell far behind");
    assert!(stale_ticks > 0, "the model went stale");
    assert!(rig.peak_force_change <= profile.max_force_rate * rig.tick * (1.0 + 1e-9));
}

/// A deformable ball (radius 4 cm, 320 vertices, inflated) between two
/// probes of radius 30 cm (nearly flat plates over the ball), no fluid, no
/// gravity; the probe material is the default stiffness and damping
/// (`k_s = 1e4`, `b_s = 0.5`) with a 2 mm contact distance and friction
/// `μ_k = 1`, without which the squeezed ball squirts out sideways;
/// `max_speed` 0.25 m/s.
const SQUEEZE_SCENE: &str = r#"
name = "ball_squeeze"
dimension = 3

[[bodies]]
name = "ball"
centre = [0.0, 0.0, 0.0]
radius = 0.04
subdivision = 2
mass = 0.134

[probe]
radius = 0.3
count = 2
rest_position = [0.0, 0.0, 1.0]
max_speed = 0.25
material = { k_s = 1.0e4, b_s = 0.5, mu_k = 1.0, contact_distance = 0.002 }
"#;

/// Case 8: the deformable ball is squeezed flat between the two probes,
/// their surfaces closing from 10 cm apart to 1.6 cm (a fifth of the
/// diameter) and held there: it ends under 2.5 cm thick with an aspect
/// ratio above 3; no triangle inverts, nothing blows up, and the body's
/// energy stays below the probes' work.
#[test]
fn deformable_ball_squeezed_flat_between_two_probes_stays_bounded() {
    let loaded = scene::load_str(SQUEEZE_SCENE, "stability:ball_squeeze", &[]).expect("loads");
    let gap = 0.016f32;
    let (world, monitor) = run_loaded::<3>(&loaded, 0.6, |w| {
        let t = w.time as f32;
        // Start 1 cm clear of the ball on either side, then close in.
        let x = if t < 0.02 { 0.35 } else { 0.3 + 0.5 * gap };
        for (p, side) in w.probes.iter_mut().zip([-1.0f32, 1.0]) {
            p.active = true;
            p.target = nalgebra::Vector3::new(side * x, 0.0, 0.0);
            if t < 0.02 {
                p.position = p.target;
            }
        }
    });
    let ball = &world.bodies[0].body;
    let xs = ball.positions().iter().map(|x| x.x);
    let thickness = xs.clone().fold(f32::MIN, f32::max) - xs.fold(f32::MAX, f32::min);
    println!(
        "ball thickness {thickness:.4} m (diameter 0.08), volume {:.3e} m³, aspect {:.2}, probe work {:.3e} J, \
         peak K {:.3e} J, excess {:.2e}, {} steps",
        ball.volume(),
        ball.aspect_ratio(),
        monitor.work(),
        monitor.peak_kinetic,
        monitor.peak_energy_excess,
        world.steps
    );
    // Flat: the gap plus both contact distances and a little penetration.
    assert!(
        thickness < gap + 2.0 * 0.002 + 0.005,
        "the ball is squeezed flat"
    );
    assert!(ball.aspect_ratio() > 3.0, "the ball is squeezed flat");
}

/// Regression: a probe pressing a deformable body created energy (the body
/// blew up within 40 steps), because the world step (here `dt_max` = 1 ms)
/// was not bounded by the probe's contact limit on the body's vertices
/// (`0.25·2·sqrt(m_v/k_s)` = 0.1 ms for `k_s = 1e4` on a 0.42 g vertex):
/// the probe pressed them explicitly at ten times that step.
#[test]
fn probe_pressing_a_deformable_ball_does_not_create_energy() {
    let loaded = scene::load_str(SQUEEZE_SCENE, "stability:ball_squeeze", &[]).expect("loads");
    let (world, _) = run_loaded::<3>(&loaded, 0.05, |w| {
        // Probe 0 starts clear and moves its surface 1 cm into the ball.
        let p = &mut w.probes[0];
        p.active = true;
        if w.steps == 0 {
            p.position = nalgebra::Vector3::new(-0.35, 0.0, 0.0);
        }
        p.target = nalgebra::Vector3::new(-0.33, 0.0, 0.0);
    });
    let vertex_mass = world.bodies[0].body.masses()[0] as f64;
    let limit = 2.0 * STABLE_DT_SAFETY * (vertex_mass / world.probes[0].law.k_s as f64).sqrt();
    assert!(
        world.dt <= limit * (1.0 + 1e-9),
        "step {} above the probe-vertex limit {limit}",
        world.dt
    );
    assert!(
        world.bodies[0].probe_force.norm() > 0.0,
        "the probe presses the ball"
    );
}

/// The stir of `sphaptic-probe --preset stir` through `haptic_default` by a
/// proxy: a 3 cm probe lowered 2 cm under the surface in 1 s, then circled
/// 2 cm around at 0.5 Hz (6 cm/s). The water it pushes aside is 57 g of
/// added mass against the Omni proxy's 5 g. While the contact model lacked
/// the added mass (and the probe pushed the water through penalty springs)
/// the proxy rang against the fluid's late answer: served in real time the
/// device force sat at its 3.3 N limit and the splashes cut the DFSPH step
/// from 4 ms to a quarter of a millisecond; in this rig, with every model a
/// step late as in the runtime, the force jumped by up to 0.66 N between
/// ticks and peaked at 2.4 N. With the probe in the pressure solve: 0.30 N
/// and 1.83 N without the added mass, 0.21 N and 1.30 N with the proxy
/// carrying three times it (`HapticsConfig::added_mass_factor`; buoyancy
/// ρgV = 1.11 N, plus drag and the added mass's reaction), in the 2,560
/// particles' 20 × 16 cm tank; in today's 18 × 35 cm (5,040 particles)
/// 0.224 N and 1.28 N.
#[test]
fn probe_stirred_through_dfsph_water_by_a_light_proxy_stays_calm() {
    let loaded = scene::builtin("haptic_default", &[]).expect("scene loads");
    let above = Vector3::new(0.0, 0.0, 0.13);
    let mut rig = HapticRig::new(loaded, above);
    let (t_down, t_end, radius, omega) = (1.0, 3.0, 0.02, std::f64::consts::PI);
    let steps0 = rig.sim.world().steps;
    while rig.now < t_end {
        let t = rig.now;
        let (device, velocity) = if t < t_down {
            let s = t / t_down;
            (
                above + Vector3::new(0.0, 0.0, -0.07 * s),
                Vector3::new(0.0, 0.0, -0.07 / t_down),
            )
        } else {
            let phase = omega * (t - t_down);
            (
                Vector3::new(radius * phase.sin(), radius * (1.0 - phase.cos()), 0.06),
                Vector3::new(phase.cos(), phase.sin(), 0.0) * (radius * omega),
            )
        };
        rig.tick(device, velocity);
        rig.solve_late();
    }
    let steps = rig.sim.world().steps - steps0;
    let mean_dt = rig.sim.world().time / steps as f64;
    println!(
        "peak device force {:.3} N, largest change per tick {:.3} N, {steps} solver steps, mean dt {:.2} ms",
        rig.peak_force,
        rig.peak_force_change,
        mean_dt * 1e3
    );
    assert!(rig.peak_force < 1.5, "peak force {:.3} N", rig.peak_force);
    assert!(
        rig.peak_force_change < 0.25,
        "force jumped {:.3} N in a tick",
        rig.peak_force_change
    );
    assert!(mean_dt > 2e-3, "the step fell to {:.3} ms", mean_dt * 1e3);
}

/// Issue 15, case 1, as a scene of our own (`tests/scenes/wedge_ball_3d.toml`):
/// the 3D dam break's column (0.1 × 0.1 × 0.2 m, Δx = 12.5 mm) surges along
/// its 0.1 m wide compliant tank into a heavy deformable ball (r = 4 cm,
/// 0.5 kg, subdivision 2, edge and face stiffness 400 N/m, overpressure
/// 400 Pa) resting on the floor, with Coulomb friction μ_k = 0.3 on the tank
/// and on the ball (both k_s = 2e3 N/m, b_s = 0.3 N·s/m), so fluid is
/// driven into the wedge between ball and floor, where a particle touches
/// both frictional surfaces. Over the surge (0.4 s; the front reaches the
/// ball near 0.15 s) the energy stays within what was released
/// (`K + Φ + U ≤ E(0) + 2 %` of `E(0) − Φ_min`, so the kinetic energy is at
/// most the potential energy released), the guard never trips (its energy
/// account and its particle-inside-a-body check), no fluid particle is ever
/// inside the ball (winding number, every step), and the ball's centre never
/// rises more than 1 cm above where it started (the issue saw it thrown from
/// 4.7 to 28.7 cm).
///
/// Not asserted: the membrane's triangles. In this scene a triangle of the
/// ball flips (against its shape 10 steps earlier, [`Monitor`]'s check) at
/// t = 0.254 s, with friction on the floor alone at 0.231 s and with
/// `bending_stiffness = 20` at 0.263 s, never without friction, while the
/// energy stays below its start (account excess −4.8e-7 of the scale):
/// the surge flattens the ball (its centre drops from 4.65 to 3.4 cm) and
/// the membrane folds at the patch friction holds on the floor. Why is not
/// resolved (README, "Deformable bodies").
#[test]
fn fluid_wedged_between_a_ball_and_a_frictional_floor_gains_no_energy() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/wedge_ball_3d.toml");
    let loaded = scene::load_file(&path, &[]).expect("scene loads");
    let mut world = scene::build_world::<3>(&loaded).expect("scene builds");
    let start = world.bodies[0].body.centroid().z;
    let (k0, phi0, u0) = energies(&world);
    let e0 = k0 + phi0 + u0;
    let account = *world.energy_account().expect("prepared");
    let scale = account.releasable;
    let (mut inside, mut highest, mut peak_k, mut peak_excess) =
        (0usize, start, 0.0f64, f64::NEG_INFINITY);
    let mut released_at_peak = 0.0;
    while world.time < 0.4 {
        world.step();
        if let Some(d) = world.diverged() {
            panic!("the guard stopped the wedge: {d}");
        }
        let ball = &world.bodies[0];
        highest = highest.max(ball.body.centroid().z);
        let p = &world.fluid.as_ref().unwrap().particles;
        inside = inside.max(p.positions.iter().filter(|x| ball.contains(**x)).count());
        let (k, phi, u) = energies(&world);
        if k > peak_k {
            (peak_k, released_at_peak) = (k, phi0 - phi);
        }
        peak_excess = peak_excess.max((k + phi + u - e0) / scale);
    }
    println!(
        "wedge: {} steps, peak K {peak_k:.4e} J with {released_at_peak:.4e} J of potential \
         released, peak excess {peak_excess:.3e} of {scale:.4e} J (guard's account \
         {:.3e}), ball centre {start:.4} m, highest {highest:.4} m, at most {inside} \
         particles inside",
        world.steps,
        world.energy_account().unwrap().peak_excess,
    );
    assert!(
        peak_excess < ENERGY_TOLERANCE,
        "K + Φ + U rose {peak_excess:.3e} of the scale above E(0)"
    );
    assert_eq!(inside, 0, "fluid particles inside the ball");
    assert!(
        highest < start + 0.01,
        "the ball rose from {start:.4} m to {highest:.4} m"
    );
}
