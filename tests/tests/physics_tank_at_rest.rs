//! Water at rest in a tank (3D, `server/scenes/tank_at_rest_3d.toml`) against the
//! hydrostatic pressure `p = ρ0 g d`, with kinetic-energy decay and no
//! leakage, for both wall models and both fluid methods.

use sphaptic_server::scene;
use sphaptic_server::sim::Vec3;
use sphaptic_server::validation::{HydrostaticProfile, step_density_error};

/// Side of the tank (m) and gravity (m/s²).
const SIDE: f32 = 0.15;
const G: f32 = 9.81;
const RHO0: f32 = 1000.0;

/// Runs the tank for `seconds` and checks rest, containment and, with a
/// `tolerance`, the hydrostatic profile of the last fifth of the run.
/// Returns the largest mean density error a step of the last fifth left
/// ([`step_density_error`]).
fn tank_settles_to_hydrostatic(overrides: &[&str], seconds: f64, tolerance: Option<f64>) -> f64 {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = scene::builtin("tank_at_rest_3d", &overrides).expect("scene loads");
    let mut world = scene::build_world::<3>(&loaded).expect("scene builds");
    let mut ke_max = 0.0f64;
    let mut ke_late = 0.0f64;
    let mut density_error = 0.0f64;
    let mut profile = HydrostaticProfile::<3>::new(5, Vec3::zeros(), Vec3::new(SIDE, SIDE, 0.3));
    while world.time < seconds {
        world.step();
        let sph = world.fluid.as_ref().unwrap();
        let ke = sph.particles.kinetic_energy();
        ke_max = ke_max.max(ke);
        if world.time > 0.8 * seconds {
            ke_late = ke_late.max(ke);
            profile.add(sph);
            let e = step_density_error(sph, RHO0 as f64).mean_density_error;
            density_error = density_error.max(f64::from(e));
        }
    }
    let p = &world.fluid.as_ref().unwrap().particles;
    // No particle leaves the tank (walls at 0 and 0.15, floor at 0).
    let outside = p
        .positions
        .iter()
        .filter(|x| x.x < 0.0 || x.x > SIDE || x.y < 0.0 || x.y > SIDE || x.z < 0.0)
        .count();
    assert_eq!(outside, 0, "particles left the tank");
    // The fluid comes to rest: the kinetic energy of the last fifth is a
    // small fraction of the potential-energy scale M g H (H the tank side).
    let weight_height = p.mass as f64 * p.len() as f64 * (G * SIDE) as f64;
    println!(
        "kinetic energy: peak {ke_max:.3e} J, late {ke_late:.3e} J ({:.2e} M g H)",
        ke_late / weight_height
    );
    assert!(
        ke_late < 1e-4 * weight_height,
        "kinetic energy did not decay: late {ke_late:.3e} J, M g H {weight_height:.3e} J"
    );
    let Some(tolerance) = tolerance else {
        return density_error;
    };
    let mut failures = Vec::new();
    let bins = profile.bins(RHO0 as f64, G as f64, 10);
    for b in &bins {
        let (d, mean_p, expected) = (b.depth, b.pressure, b.hydrostatic);
        let err = b.error.abs();
        println!(
            "depth {d:.3} m: p = {mean_p:.1} Pa, ρgd = {expected:.1} Pa, error {:.1} %",
            100.0 * err
        );
        if err >= tolerance {
            failures.push(format!(
                "pressure at depth {d:.3} m is {mean_p:.1} Pa, ρ0 g d = {expected:.1} Pa ({:.1} % off)",
                100.0 * err
            ));
        }
    }
    let checked = bins.len();
    assert!(failures.is_empty(), "{failures:#?}");
    assert!(checked >= 3, "too few depth bins sampled ({checked})");
    density_error
}

/// The paper's method in the tank as shipped (1 cm spacing, about 200
/// particles 3h from the walls; at 1.25 cm, 40, and a bin 2.4 % off).
#[test]
fn hydrostatic_pressure_matches_rho_g_depth_with_boundary_particles() {
    tank_settles_to_hydrostatic(&[], 1.0, Some(0.02));
}

/// The tank's `solver.method = "dfsph"` run with the implicit method's own
/// step bound.
const DFSPH: [&str; 3] = [
    "fluid.spacing=0.0125",
    "solver.method=\"dfsph\"",
    "solver.dt_max=0.001",
];

#[test]
fn dfsph_tank_comes_to_rest_without_leaking() {
    tank_settles_to_hydrostatic(&DFSPH, 1.0, None);
}

/// The implicit method's hydrostatic tank at a resolution fine enough for
/// 2 % per depth bin: at 1.25 cm the interior (3h from the walls) holds
/// about 40 particles and a bin's mean swings by 3-4 % with the solve's
/// per-step pressures; at 7.5 mm it holds about 1,000.
#[test]
fn hydrostatic_pressure_matches_rho_g_depth_with_dfsph() {
    let fine = ["fluid.spacing=0.0075", DFSPH[1], DFSPH[2]];
    let density_error = tank_settles_to_hydrostatic(&fine, 1.0, Some(0.02));
    // The constant-density solve reached its tolerance (0.1 %) every step.
    println!("largest mean density error of a late step: {density_error:.2e}");
    assert!(
        density_error <= 1e-3,
        "mean density error {density_error:.2e} above 1e-3"
    );
}
