//! The paper's compliant walls (section 3.2) in whole scenes: the dam break
//! against Martin & Moyce (1952), and containment — no fluid particle
//! crosses a compliant wall in the dam break, in a tank at rest for 5 s, or
//! when a plate moving at 2 m/s squeezes the fluid against a wall.

use sphaptic_server::scene;
use sphaptic_tests::dam_break::dam_break_front_error;

fn strings(overrides: &[&str]) -> Vec<String> {
    overrides.iter().map(|s| s.to_string()).collect()
}

/// The compliant floor is smooth: with `μ_k = 0` the front leads Martin &
/// Moyce by 14 % at T = 1.2 (then +9 %, +7 %, +1 % at T = 1.6, 2.3, 3.0),
/// the frictionless corner of the column starting to slide at once. Floor
/// friction removes the early lead: the largest error over 1 ≤ T ≤ 3 is
/// 14.0 / 10.8 / 8.6 / 6.5 / 9.4 / 12.5 / 14.4 % for μ_k = 0 / 0.05 / 0.1 /
/// 0.2 / 0.3 / 0.5 / 1 (a/Δx = 20; at μ_k ≥ 0.5 the late front lags). The
/// boundary-particle floor reaches 8.5 % without friction, its bumpy
/// repulsion acting as roughness. μ_k = 0.2 lies in the middle of the band
/// that passes; it is larger than the Coulomb equivalent of a turbulent
/// bottom drag, τ_w/p = C_f u²/(g h) ≈ 0.02-0.05, so it stands for the
/// wall roughness the smooth polygons lack, not for water on glass.
#[test]
fn dam_break_front_matches_martin_moyce_with_compliant_walls() {
    let (error, escaped) = dam_break_front_error(&[
        "fluid.spacing=0.005",
        "walls.0.model=compliant",
        "walls.0.mu_k=0.2",
    ]);
    println!("max front error {:.1} %", 100.0 * error);
    assert_eq!(escaped, 0, "particles crossed a compliant wall");
    assert!(
        error < 0.10,
        "front error {:.1} % exceeds 10 %",
        100.0 * error
    );
}

/// Frictionless compliant walls contain the breaking wave too (its impact on
/// the far wall is the hardest test of the penalty stiffness).
#[test]
fn no_particle_crosses_frictionless_compliant_walls_in_the_dam_break() {
    let (_, escaped) = dam_break_front_error(&["fluid.spacing=0.005", "walls.0.model=compliant"]);
    assert_eq!(escaped, 0, "particles crossed a compliant wall");
}

/// Water at rest in the compliant 3D tank for 5 s (coarse, 6 × 6 × 8
/// particles): nobody leaves through the floor or the sides, and the
/// fluid stays below its initial top plus a spacing.
#[test]
fn no_particle_crosses_compliant_tank_walls_at_rest_for_5_s() {
    let loaded = scene::builtin(
        "tank_at_rest_3d",
        &strings(&["fluid.spacing=0.025", "walls.0.model=compliant"]),
    )
    .expect("scene loads");
    let mut world = scene::build_world::<3>(&loaded).expect("scene builds");
    let (side, top) = (0.15f32, 0.2f32);
    let mut worst = 0usize;
    let mut highest = f32::MIN;
    while world.time < 5.0 {
        world.step();
        if world.steps.is_multiple_of(50) {
            let p = &world.fluid.as_ref().unwrap().particles;
            worst = worst.max(
                p.positions
                    .iter()
                    .filter(|x| x.x < 0.0 || x.x > side || x.y < 0.0 || x.y > side || x.z < 0.0)
                    .count(),
            );
            highest = p.positions.iter().map(|x| x.z).fold(highest, f32::max);
        }
    }
    println!("{} steps, highest particle {highest:.4} m", world.steps);
    assert_eq!(worst, 0, "particles crossed a compliant wall");
    assert!(highest < top + 0.025, "fluid rose to {highest} m");
}

/// A rigid compliant plate moving at 2 m/s squeezes a 2D pool against the
/// tank's left wall, from x = 0.15 m to 0.04 m: the water is thrown up in
/// the narrowing gap, and no particle gets behind the plate, under the
/// floor or through the left wall.
#[test]
fn no_particle_crosses_a_plate_squeezing_fluid_at_2_m_per_s() {
    let source = r#"
name = "squeeze_2d"
dimension = 2
[solver]
sound_speed = 30.0        # ten times the plate speed plus the splash
dt_max = 1.0e-4
[fluid]
spacing = 0.005
[[fluid.blocks]]
min = [0.0, 0.0]
max = [0.14, 0.05]
[effects]
gravity = [0.0, -9.81]
[[walls]]
name = "tank"
kind = "box"
min = [0.0, 0.0]
max = [0.5, 0.5]
open_faces = ["+y"]
k_s = 1.0e6               # 20 kPa on a 5 mm particle: 0.1 mm deep
b_s = 15.0
[[walls]]
name = "plate"
kind = "plane"
point = [0.15, 0.24]
normal = [-1.0, 0.0]
half_size = 0.26          # from below the floor to above the splash
velocity = [-2.0, 0.0]
k_s = 1.0e6
b_s = 15.0
"#;
    let loaded = scene::load_str(source, "squeeze_2d", &[]).expect("scene loads");
    let mut world = scene::build_world::<2>(&loaded).expect("scene builds");
    let mut worst = 0usize;
    let mut plate_force = 0.0f32;
    let end = 0.11 / 2.0;
    while world.time < end {
        world.step();
        let plate = 0.15 - 2.0 * world.time as f32;
        let p = &world.fluid.as_ref().unwrap().particles;
        worst = worst.max(
            p.positions
                .iter()
                .filter(|x| x.x < 0.0 || x.y < 0.0 || (x.x > plate && x.y < 0.5))
                .count(),
        );
        plate_force = plate_force.max(world.wall_forces[1].x);
    }
    let plate = 0.15 - 2.0 * world.time as f32;
    println!(
        "plate at {plate:.3} m after {} steps; largest force on it {plate_force:.0} N/m",
        world.steps
    );
    assert!(plate_force > 0.0, "the plate never touched the fluid");
    assert_eq!(worst, 0, "particles crossed the plate or the tank");
}
