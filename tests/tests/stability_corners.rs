//! Every corner of the solver parameters the scene validator accepts
//! either is rejected at load or runs bounded (issue 15): the artificial
//! viscosity's `α` (eq. 7) at 0, the shipped scenes' 0.1 and 10, `β` at 0
//! and 10, `cfl` at 0.3 (`haptic_wcsph`'s), 0.4 and 1, `h/Δx` at 1 and 2,
//! and the sound speed just above the free-fall speed `sqrt(2gH)` and just
//! below the largest that `solver.dt_min` admits, all 72 combinations, on
//! a coarse 2D dam break (Δx = 1 cm, 200 particles, H = 0.2 m) for 0.1 s
//! with `solver.dt_max` lifted, so that the fluid's own step limits alone
//! set the step. WCSPH's least damping, `α ≥ 3.5·Θ³` with `Θ` the Courant
//! number of the signal speed at rest (`cfl ≤ (α/3.5)^(1/3)` where the
//! signal criterion sets the step, `scene/solver.rs`), refuses the 24 at
//! `α = 0` naming `solver.alpha` and the 16 at `α = 0.1` with `cfl` 0.4
//! and 1 naming `solver.cfl`; the test asserts those keys and that the
//! other 32 run bounded.
//!
//! "Bounded": after every step the state is finite, every density
//! positive, every speed below `10·sqrt(2gH)` (ten times the fastest a
//! column of height `H` can fall), every particle inside the tank (within
//! one spacing), the step not below half of `solver.dt_min`, and the
//! corner done within [`WALL_LIMIT`]. The stability suite's energy bound
//! is not asserted: at `α = 0` (refused now) `K + Φ + U` rose 2-3 % of its
//! scale above its start within the first milliseconds at every sound
//! speed, beyond that bound's 2 % tolerance, with speeds below 1 m/s; the
//! energy the fluid stores in the boundary particles' repulsion is not in
//! that sum.
//!
//! Before the rule, six of the eight inviscid corners at the largest sound
//! speed (then at `cfl` 0.4 and 1) exceeded the bound. Between the corners,
//! probed with this harness at the largest sound speed: at `α` 0.01, 0.03,
//! 0.1 and 0.3 the runs exceeded the bound within 0.1 s at `α/cfl³` ≤ 0.5
//! (α = 0.1 at `cfl` 0.6: within 3 ms), grew over 0.5-1 s at 2.6 and below
//! (α = 0.1 at `cfl` 0.35: 4.1 m/s, against 1.4 m/s at 0.31, settling to
//! 0.01 m/s by 3 s) and ran clean at 3.3 and above; α = 0 at `cfl` 0.2
//! held for 0.1 s and exceeded the bound at 0.18 s. The `α = 10` corners
//! pass because `0.6 α c_s` in the signal criterion shortens their step
//! sevenfold.

use sphaptic_server::scene::{self, SceneError};
use sphaptic_server::sim::world::World;
use std::time::{Duration, Instant};

/// Column height of `dam_break_2d` (m) and gravity (m/s²).
const H: f64 = 0.2;
const G: f64 = 9.81;
/// Simulated time of each corner (s).
const SECONDS: f64 = 0.1;
/// The scene's `solver.dt_min` (s): the sound-speed corner runs at about
/// this step, so it sets the cost of the sweep.
const DT_MIN: f64 = 1e-5;
/// Length of the tank (m): `walls.0` of `dam_break_2d`, from x = 0, open at the top.
const TANK_LENGTH: f32 = 0.5;
/// Wall time after which a corner counts as hung (s).
const WALL_LIMIT: Duration = Duration::from_secs(20);

/// The coarse dam break with `set` added.
fn overrides(set: &[String]) -> Vec<String> {
    let mut all = vec![
        "fluid.spacing=0.01".to_string(),
        "solver.dt_max=1".to_string(),
        format!("solver.dt_min={DT_MIN}"),
    ];
    all.extend_from_slice(set);
    all
}

/// Builds the coarse dam break with `set`; the refusal's key and message.
fn build(set: &[String]) -> Result<World<2>, (String, String)> {
    let loaded = scene::builtin("dam_break_2d", &overrides(set)).expect("overrides apply");
    scene::build_world::<2>(&loaded).map_err(|e| match e {
        SceneError::Invalid { key, message, .. } => (key, message),
        other => ("other".into(), other.to_string()),
    })
}

/// The largest sound speed the validator admits with `set`, read from the
/// refusal of an absurd one ("c_s ≤ X m/s would hold").
fn largest_sound_speed(set: &[String]) -> f64 {
    let mut absurd = set.to_vec();
    absurd.push("solver.sound_speed=1e9".into());
    let (key, message) = build(&absurd).err().expect("1e9 m/s is refused");
    assert_eq!(key, "solver.sound_speed", "{message}");
    let holds = message.split("c_s ≤ ").nth(1).expect("names what holds");
    holds
        .split(" m/s")
        .next()
        .unwrap()
        .parse()
        .expect("a number")
}

/// What a corner did.
struct Run {
    steps: u64,
    min_dt: f64,
    max_speed: f64,
    wall: Duration,
}

/// Runs `world` for [`SECONDS`], checking every step; the first breach.
fn run_bounded(mut world: World<2>) -> Result<Run, String> {
    let bound = 10.0 * (2.0 * G * H).sqrt();
    let start = Instant::now();
    let (mut min_dt, mut max_speed) = (f64::INFINITY, 0.0f64);
    while world.time < SECONDS {
        let dt = world.step();
        min_dt = min_dt.min(dt);
        let p = &world.fluid.as_ref().unwrap().particles;
        let speed = p
            .velocities
            .iter()
            .map(|v| f64::from(v.norm()))
            .fold(0.0, f64::max);
        max_speed = max_speed.max(speed);
        let t = world.time;
        if !speed.is_finite() || speed > bound {
            return Err(format!(
                "t = {t:.4} s: speed {speed:.3e} m/s beyond 10·sqrt(2gH) = {bound:.2} m/s"
            ));
        }
        if let Some(rho) = p.densities.iter().find(|r| !r.is_finite() || **r <= 0.0) {
            return Err(format!("t = {t:.4} s: density {rho}"));
        }
        if dt < 0.5 * DT_MIN {
            return Err(format!(
                "t = {t:.4} s: step {dt:.3e} s below half of dt_min"
            ));
        }
        let dx = world.fluid.as_ref().unwrap().spacing;
        let p = &world.fluid.as_ref().unwrap().particles;
        if let Some(x) = p
            .positions
            .iter()
            .find(|x| x.x < -dx || x.x > TANK_LENGTH + dx || x.y < -dx)
        {
            return Err(format!("t = {t:.4} s: a particle at {x:?} left the tank"));
        }
        if start.elapsed() > WALL_LIMIT {
            return Err(format!("t = {t:.4} s after {WALL_LIMIT:?}: hung"));
        }
    }
    Ok(Run {
        steps: world.steps,
        min_dt,
        max_speed,
        wall: start.elapsed(),
    })
}

/// The corners' `α` of eq. (7): none, the shipped scenes' 0.1 and the
/// largest accepted.
const ALPHAS: [f64; 3] = [0.0, 0.1, 10.0];
/// The corners' `cfl`: `haptic_wcsph`'s 0.3 (just inside the least-damping
/// rule at `α = 0.1`, cfl ≤ 0.306), 0.4 and the largest accepted.
const CFLS: [f64; 3] = [0.3, 0.4, 1.0];

/// One corner: its overrides and the key the validator refuses it under,
/// if it should.
struct Corner {
    set: Vec<String>,
    refused_under: Option<&'static str>,
}

/// Every combination of [`ALPHAS`], `β` 0 and 10, [`CFLS`], `h/Δx` 1 and 2
/// and the sound speed at `1.01·sqrt(2gH)` and just below the largest
/// `solver.dt_min` admits. WCSPH's least damping `cfl ≤ (α/3.5)^(1/3)`
/// (`scene/solver.rs`) refuses `α = 0` naming `solver.alpha` and `α = 0.1`
/// beyond `cfl = 0.306` naming `solver.cfl`.
fn corners() -> Vec<Corner> {
    let mut all = Vec::new();
    for alpha in ALPHAS {
        for beta in [0.0, 10.0] {
            for cfl in CFLS {
                for h_over_spacing in [1.0, 2.0] {
                    for largest in [false, true] {
                        let mut set = vec![
                            format!("solver.alpha={alpha}"),
                            format!("solver.beta={beta}"),
                            format!("solver.cfl={cfl}"),
                            format!("solver.h_over_spacing={h_over_spacing}"),
                        ];
                        let c = if largest {
                            0.999 * largest_sound_speed(&set)
                        } else {
                            1.01 * (2.0 * G * H).sqrt()
                        };
                        set.push(format!("solver.sound_speed={c}"));
                        let refused_under = if alpha == 0.0 {
                            Some("solver.alpha")
                        } else if alpha == 0.1 && cfl > 0.306 {
                            Some("solver.cfl")
                        } else {
                            None
                        };
                        all.push(Corner { set, refused_under });
                    }
                }
            }
        }
    }
    all
}

#[test]
fn every_corner_of_alpha_beta_cfl_sound_speed_and_h_runs_bounded_or_is_rejected() {
    let mut failures = Vec::new();
    let (mut ran, mut rejected) = (0, 0);
    for Corner { set, refused_under } in corners() {
        let label = format!("{:?}", &set[..]);
        match (build(&set), refused_under) {
            (Err((key, message)), Some(expected)) if key == expected => {
                rejected += 1;
                println!("{label}: rejected, `{key}`: {message}");
            }
            (Err((key, message)), _) => {
                failures.push(format!(
                    "{label}: rejected under `{key}`, expected {refused_under:?}: {message}"
                ));
            }
            (Ok(_), Some(expected)) => {
                failures.push(format!(
                    "{label}: accepted, expected a refusal under `{expected}`"
                ));
            }
            (Ok(world), None) => match run_bounded(world) {
                Ok(run) => {
                    ran += 1;
                    println!(
                        "{label}: {} steps, min dt {:.3e} s, max speed {:.3} m/s, {:.2} s",
                        run.steps,
                        run.min_dt,
                        run.max_speed,
                        run.wall.as_secs_f64()
                    );
                }
                Err(e) => failures.push(format!("{label}: {e}")),
            },
        }
    }
    println!("{ran} corners ran bounded, {rejected} were rejected at load");
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn values_just_outside_the_accepted_ranges_are_rejected_naming_their_key() {
    for (set, key) in [
        ("solver.alpha=10.01", "solver.alpha"),
        ("solver.beta=-0.01", "solver.beta"),
        ("solver.cfl=1.01", "solver.cfl"),
        ("solver.h_over_spacing=0.99", "solver.h_over_spacing"),
        ("solver.h_over_spacing=2.01", "solver.h_over_spacing"),
        ("solver.sound_speed=1.95", "solver.sound_speed"),
    ] {
        let Err((k, message)) = build(&[set.to_string()]) else {
            panic!("{set} was accepted");
        };
        assert_eq!(k, key, "{set}: {message}");
    }
    // Just above the largest sound speed the validator names.
    let set = ["solver.alpha=10".to_string()];
    let c = largest_sound_speed(&set);
    let (key, _) = build(&[set[0].clone(), format!("solver.sound_speed={}", 1.001 * c)])
        .err()
        .expect("above the limit is refused");
    assert_eq!(key, "solver.sound_speed");
    // Just above and below the largest cfl the validator names at the
    // scenes' α = 0.1: (α/3.5)^(1/3) = 0.3057.
    let (key, message) = build(&["solver.cfl=0.4".to_string()])
        .err()
        .expect("cfl = 0.4 at α = 0.1 is refused");
    assert_eq!(key, "solver.cfl", "{message}");
    let holds: f64 = message
        .split("^(1/3) = ")
        .nth(1)
        .expect("names what holds")
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .expect("a number");
    assert!((holds - 0.3057).abs() < 1e-4, "{message}");
    let (key, _) = build(&[format!("solver.cfl={}", 1.001 * holds)])
        .err()
        .expect("above the limit is refused");
    assert_eq!(key, "solver.cfl");
    assert!(build(&[format!("solver.cfl={}", 0.999 * holds)]).is_ok());
    // Without α no cfl holds.
    let (key, message) = build(&["solver.alpha=0".to_string(), "solver.cfl=0.05".to_string()])
        .err()
        .expect("α = 0 is refused");
    assert_eq!(key, "solver.alpha", "{message}");
}
