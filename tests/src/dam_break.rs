//! The 2D dam break of `server/scenes/dam_break_2d.toml` measured against Martin &
//! Moyce (1952), shared by the boundary-particle and compliant-wall tests.

use sphaptic_server::scene;
use sphaptic_server::validation::{
    FrontPoint, interpolate, martin_moyce, max_front_error, surge_front,
};

/// Column width a (m) and tank size of the 2D dam break.
const A: f64 = 0.1;
const TANK: (f32, f32) = (0.5, 0.3);

/// Runs the 2D dam break to T = 3.2 with `overrides`; returns the front
/// error over 1 ≤ T ≤ 3 and the most particles outside the tank at any
/// sampled instant.
pub fn dam_break_front_error(overrides: &[&str]) -> (f64, usize) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = scene::builtin("dam_break_2d", &overrides).expect("scene loads");
    let mut world = scene::build_world::<2>(&loaded).expect("scene builds");
    let t_scale = (2.0 * 9.81 / A).sqrt();
    let band = 4.0 * world.fluid.as_ref().unwrap().spacing as f64;
    let mut series = Vec::new();
    let mut escaped = 0;
    while world.time * t_scale < 3.2 {
        world.step();
        if world.steps.is_multiple_of(20) {
            let z = surge_front(&world, 0.0, 0.0, band) / A;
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
    for p in martin_moyce().iter().filter(|p| p.t >= 1.0 && p.t <= 3.0) {
        let z = interpolate(&series, p.t).expect("covered");
        println!(
            "T = {:.2}: Z = {z:.3}, Martin & Moyce {:.3} ({:+.1} %)",
            p.t,
            p.z,
            100.0 * (z - p.z) / p.z
        );
    }
    (error, escaped)
}
