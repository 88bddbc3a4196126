//! The 2D dam break of `scenes/dam_break_2d.toml` (n² = 2 column) against
//! Martin & Moyce (1952): surge front Z = x/a against T = t·sqrt(2g/a)
//! within 10 % for 1 ≤ T ≤ 3, and no particle leaves the tank.

use sphaptic_server::scene;
use sphaptic_server::validation::{FrontPoint, martin_moyce, max_front_error, surge_front};

/// Column width a (m) and tank size of the scene.
const A: f64 = 0.1;
const TANK: (f32, f32) = (0.5, 0.3);

/// Runs the dam break to T = 3.2 with `overrides`; returns the front error
/// and the number of particles that left the tank at any sampled instant.
fn dam_break_front_error(overrides: &[&str]) -> (f64, usize) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = scene::builtin("dam_break_2d", &overrides).expect("scene loads");
    let mut world = scene::build_world::<2>(&loaded).expect("scene builds");
    let t_scale = (2.0 * 9.81 / A).sqrt();
    let mut series = Vec::new();
    let mut escaped = 0;
    while world.time * t_scale < 3.2 {
        world.step();
        if world.steps.is_multiple_of(20) {
            let z = surge_front(&world, 0.0, 0.0, 0.02) / A;
            series.push(FrontPoint {
                t: world.time * t_scale,
                z,
            });
            let p = &world.fluid.as_ref().unwrap().particles;
            escaped = escaped.max(
                p.positions
                    .iter()
                    .filter(|x| x.x < 0.0 || x.x > TANK.0 || x.y < 0.0)
                    .count(),
            );
        }
    }
    let error = max_front_error(&series, &martin_moyce(), 1.0, 3.0).expect("run covers 1 ≤ T ≤ 3");
    (error, escaped)
}

#[test]
fn dam_break_front_matches_martin_moyce_with_boundary_particles() {
    // a / Δx = 20.
    let (error, escaped) = dam_break_front_error(&["fluid.spacing=0.005"]);
    println!("max front error {:.1} %", 100.0 * error);
    assert_eq!(escaped, 0, "particles left the tank");
    assert!(
        error < 0.10,
        "front error {:.1} % exceeds 10 %",
        100.0 * error
    );
}
