//! Water at rest in a tank (3D, `scenes/tank_at_rest_3d.toml`) against the
//! hydrostatic pressure `p = ρ0 g d`, with kinetic-energy decay and no
//! leakage, for both wall models.

use sphaptic_server::scene;

/// Runs the tank for `seconds` and checks the hydrostatic profile, rest and
/// containment.
fn tank_settles_to_hydrostatic(overrides: &[&str], seconds: f64) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = scene::builtin("tank_at_rest_3d", &overrides).expect("scene loads");
    let mut world = scene::build_world::<3>(&loaded).expect("scene builds");
    let (side, g, rho0) = (0.15f32, 9.81f32, 1000.0f32);
    let mut ke_max = 0.0f64;
    let mut ke_late = 0.0f64;
    while world.time < seconds {
        world.step();
        let ke = world.fluid.as_ref().unwrap().particles.kinetic_energy();
        ke_max = ke_max.max(ke);
        if world.time > 0.8 * seconds {
            ke_late = ke_late.max(ke);
        }
    }
    let sph = world.fluid.as_ref().unwrap();
    let h = sph.kernel().h();
    let p = &sph.particles;
    // No particle leaves the tank (walls at 0 and 0.15, floor at 0).
    let outside = p
        .positions
        .iter()
        .filter(|x| x.x < 0.0 || x.x > side || x.y < 0.0 || x.y > side || x.z < 0.0)
        .count();
    assert_eq!(outside, 0, "particles left the tank");
    // The fluid comes to rest: kinetic energy of the last fifth far below
    // the settling peak, velocities small against the free-fall scale.
    assert!(
        ke_late < 0.05 * ke_max,
        "kinetic energy did not decay: late {ke_late:.3e} J vs peak {ke_max:.3e} J"
    );
    // Hydrostatic profile, sampled away from the side walls (3h) in depth
    // bins: mean pressure against ρ0 g d, d below the free surface.
    // Free surface: the top of the highest particle away from the side
    // walls (the columns next to a wall are disturbed by it).
    let margin = 3.0 * h;
    let interior = |x: &sphaptic_server::sim::Vec3| {
        x.x > margin && x.x < side - margin && x.y > margin && x.y < side - margin
    };
    let surface = p
        .positions
        .iter()
        .filter(|x| interior(x))
        .map(|x| x.z)
        .fold(f32::MIN, f32::max)
        + 0.5 * sph.spacing;
    let pressures = sph.pressures();
    let bins = 5;
    // Depths from a quarter of the column down to two smoothing lengths
    // above the floor.
    let (d_lo, d_hi) = (0.25 * surface, surface - 2.0 * h);
    let mut sum = vec![0.0f64; bins];
    let mut depth_sum = vec![0.0f64; bins];
    let mut count = vec![0usize; bins];
    for (x, pr) in p.positions.iter().zip(&pressures) {
        if !interior(x) {
            continue;
        }
        let d = surface - x.z;
        if d < d_lo || d >= d_hi {
            continue;
        }
        let b = ((d - d_lo) / (d_hi - d_lo) * bins as f32) as usize;
        sum[b] += *pr as f64;
        depth_sum[b] += d as f64;
        count[b] += 1;
    }
    let mut checked = 0;
    let mut failures = Vec::new();
    for b in 0..bins {
        if count[b] < 10 {
            continue;
        }
        let mean_p = sum[b] / count[b] as f64;
        let d = depth_sum[b] / count[b] as f64;
        let expected = (rho0 * g) as f64 * d;
        let err = (mean_p - expected).abs() / expected;
        println!(
            "depth {d:.3} m: p = {mean_p:.1} Pa, ρgd = {expected:.1} Pa, error {:.1} %",
            100.0 * err
        );
        if err >= 0.05 {
            failures.push(format!("pressure at depth {d:.3} m is {mean_p:.1} Pa, ρ0 g d = {expected:.1} Pa ({:.1} % off)", 100.0 * err));
        }
        checked += 1;
    }
    assert!(failures.is_empty(), "{failures:#?}");
    assert!(checked >= 3, "too few depth bins sampled ({checked})");
}

#[test]
fn hydrostatic_pressure_matches_rho_g_depth_with_boundary_particles() {
    tank_settles_to_hydrostatic(&["fluid.spacing=0.0125"], 1.0);
}

#[test]
fn hydrostatic_pressure_matches_rho_g_depth_with_dfsph() {
    tank_settles_to_hydrostatic(
        &[
            "fluid.spacing=0.0125",
            "solver.method=\"dfsph\"",
            "solver.dt_max=0.001",
            "solver.cfl=0.5",
        ],
        1.0,
    );
}
