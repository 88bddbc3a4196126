//! Scenes that cannot be stable (issue 6, part 2) or cannot keep their
//! initial state (a lattice that leaves a periodic seam open) are rejected at load time,
//! with an error naming the key, the limit it breaks and the value that
//! would hold; values just inside each limit build.

use sphaptic_server::scene::{self, Place, SceneError};
use sphaptic_server::sim::boundary::compliant::STABLE_DT_SAFETY;

/// Builds the 3D built-in scene `name` with `set`; the error's key and
/// message when it is refused.
fn build(name: &str, set: &[String]) -> Result<(), (String, String)> {
    let loaded = scene::builtin(name, set).map_err(|e| ("load".to_string(), e.to_string()))?;
    match scene::build(&loaded) {
        Ok(_) => Ok(()),
        Err(SceneError::Invalid { key, message, .. }) => Err((key, message)),
        Err(e) => Err(("other".into(), e.to_string())),
    }
}

fn rejected(name: &str, set: &[String]) -> (String, String) {
    match build(name, set) {
        Ok(()) => panic!("{set:?} was accepted"),
        Err(e) => e,
    }
}

fn set(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// Particle mass of the default haptic scene (1 cm water, kg).
const MASS_3D: f64 = 1000.0 * 1e-6;
/// Default `solver.dt_min` (s).
const DT_MIN: f64 = 1e-6;

#[test]
fn wall_stiffness_above_the_contact_limit_at_dt_min_is_rejected_naming_the_largest_that_holds() {
    let k_max = MASS_3D * (2.0 * STABLE_DT_SAFETY / DT_MIN).powi(2);
    let (key, message) = rejected("haptic_wcsph", &[format!("walls.0.k_s={}", 1.01 * k_max)]);
    assert_eq!(key, "walls.0.k_s");
    assert!(message.contains("0.25·2·sqrt(m_p/k_s)"), "{message}");
    assert!(message.contains("solver.dt_min"), "{message}");
    assert!(
        message.contains(&format!("k_s ≤ {k_max:.4e} N/m would hold")),
        "{message}"
    );
    build("haptic_wcsph", &[format!("walls.0.k_s={}", 0.999 * k_max)])
        .expect("the value the error names holds");
}

#[test]
fn probe_stiffness_above_the_contact_limit_is_rejected_and_a_lower_dt_min_admits_it() {
    let k_max = MASS_3D * (2.0 * STABLE_DT_SAFETY / DT_MIN).powi(2);
    let k = format!("probe.material.k_s={}", 4.0 * k_max);
    let (key, message) = rejected("haptic_wcsph", std::slice::from_ref(&k));
    assert_eq!(key, "probe.material.k_s");
    assert!(message.contains("would hold"), "{message}");
    // Half the step admits four times the stiffness.
    build(
        "haptic_wcsph",
        &[k, format!("solver.dt_min={}", 0.499 * DT_MIN)],
    )
    .expect("a smaller dt_min admits it");
}

#[test]
fn wall_damping_above_the_damping_limit_is_rejected_naming_the_largest_that_holds() {
    let b_max = 2.0 * STABLE_DT_SAFETY * MASS_3D / DT_MIN;
    let (key, message) = rejected("haptic_wcsph", &[format!("walls.0.b_s={}", 2.0 * b_max)]);
    assert_eq!(key, "walls.0.b_s");
    assert!(message.contains("0.25·2·m_p/b_s"), "{message}");
    assert!(message.contains(&format!("b_s ≤ {b_max:.4e}")), "{message}");
    build("haptic_wcsph", &[format!("walls.0.b_s={}", 0.999 * b_max)]).expect("holds");
}

#[test]
fn absurd_gravity_or_body_force_is_rejected_by_the_force_criterion() {
    let (key, message) = rejected("haptic_wcsph", &set(&["effects.gravity=[0.0,0.0,-1e12]"]));
    assert_eq!(key, "effects.gravity");
    assert!(message.contains("cfl·sqrt(h/|g|)"), "{message}");
    assert!(message.contains("would hold"), "{message}");
    let (key, _) = rejected("haptic_wcsph", &set(&["effects.body_force=[1e12,0.0,0.0]"]));
    assert_eq!(key, "effects.body_force");
}

#[test]
fn sound_speed_too_fast_for_dt_min_or_below_the_free_fall_speed_is_rejected() {
    let (key, message) = rejected("haptic_wcsph", &set(&["solver.sound_speed=1e5"]));
    assert_eq!(key, "solver.sound_speed");
    assert!(message.contains("cfl·h/(c_s(1 + 0.6α))"), "{message}");
    // The column is 6 cm high: sqrt(2·9.81·0.06) = 1.085 m/s.
    let (key, message) = rejected("haptic_wcsph", &set(&["solver.sound_speed=1.0"]));
    assert_eq!(key, "solver.sound_speed");
    assert!(message.contains("sqrt(2gH) = 1.085"), "{message}");
    build("haptic_wcsph", &set(&["solver.sound_speed=1.2"])).expect("subsonic holds");
}

#[test]
fn negative_probe_damping_and_negative_haptic_times_are_rejected() {
    let (key, message) = rejected("haptic_wcsph", &set(&["probe.material.b_s=-1.0"]));
    assert_eq!(key, "probe.material");
    assert!(message.contains("b_s"), "{message}");
    for k in ["haptics.relax_time", "haptics.stale_after"] {
        let (key, _) = rejected("haptic_wcsph", &[format!("{k}=-0.05")]);
        assert_eq!(key, k);
    }
}

#[test]
fn dt_min_must_be_positive_and_not_above_dt_max() {
    for v in ["0.0", "-1e-6"] {
        let (key, _) = rejected("dam_break_2d", &[format!("solver.dt_min={v}")]);
        assert_eq!(key, "solver.dt_min");
    }
    let (key, message) = rejected("dam_break_2d", &set(&["solver.dt_min=1e-3"]));
    assert_eq!(key, "solver.dt_min");
    assert!(message.contains("dt_max"), "{message}");
}

#[test]
fn a_fluid_lattice_that_does_not_tile_its_periodic_axis_is_rejected_naming_the_spacing_that_does() {
    // tube_flow: period 0.06 m, spacing 0.004 m (15 layers). At 0.0041 m,
    // 14 layers would leave a 2.6 mm gap at the seam.
    let (key, message) = rejected("tube_flow", &set(&["fluid.spacing=0.0041"]));
    assert_eq!(key, "fluid.spacing");
    assert!(message.contains("periodic x period"), "{message}");
    assert!(message.contains("(15 layers)"), "{message}");
    // A block that does not span the period has no seam to tile.
    build(
        "tube_flow",
        &set(&[
            "fluid.spacing=0.0041",
            "fluid.blocks.0.max=[0.05,0.03,0.03]",
        ]),
    )
    .expect("a block short of the period builds");
}

#[test]
fn every_shipped_scene_passes_the_stability_limits() {
    for (name, _) in scene::BUILTIN {
        build(name, &[]).unwrap_or_else(|e| panic!("{name}: {e:?}"));
    }
}

#[test]
fn a_domain_of_zero_or_negative_extent_is_rejected_naming_file_line_and_key() {
    let flat = |max: &str| {
        let source = format!(
            "name = \"flat\"\ndimension = 2\n[fluid]\nspacing = 0.01\n[[fluid.blocks]]\nmin = [0.0, 0.0]\nmax = [0.1, 0.1]\n[effects]\ngravity = [0.0, -9.81]\n[domain]\nmin = [-0.1, -0.1]\nmax = {max}\n"
        );
        let loaded = scene::load_str(&source, "flat.toml", &[]).expect("loads");
        scene::build(&loaded).err()
    };
    for (max, axis) in [("[0.3, -0.1]", "y"), ("[-0.2, 0.3]", "x")] {
        let Some(e) = flat(max) else {
            panic!("domain.max = {max} was accepted");
        };
        let SceneError::Invalid {
            file,
            place,
            key,
            message,
        } = &e
        else {
            panic!("{e}");
        };
        assert_eq!(
            (file.as_str(), place, key.as_str()),
            (
                "flat.toml",
                &Place::Written {
                    line: 12,
                    column: 1
                },
                "domain.max"
            )
        );
        assert!(
            message.contains(&format!("no extent along {axis}")),
            "{message}"
        );
        assert!(
            e.to_string().starts_with("flat.toml:12:1: `domain.max`"),
            "{e}"
        );
    }
    assert!(flat("[0.3, 0.3]").is_none(), "a proper domain builds");
}

/// DFSPH's boundary particles cover the kernel's support up to h/Δx = 1.3:
/// the 2D dam break at its own h = 1.5Δx (a resting fluid beside its walls
/// sums 5 % over ρ0 there and erupts) is refused naming the key and what
/// holds; at 1.3, or with compliant walls, it builds.
#[test]
fn dfsph_beyond_its_boundary_particles_reach_is_rejected_naming_h_over_spacing() {
    let dfsph = "solver.method=\"dfsph\"";
    let (key, message) = rejected("dam_break_2d", &set(&[dfsph]));
    assert_eq!(key, "solver.h_over_spacing");
    assert!(message.contains("1.5 exceeds 1.3"), "{message}");
    assert!(message.contains("h_over_spacing ≤ 1.3"), "{message}");
    build("dam_break_2d", &set(&[dfsph, "solver.h_over_spacing=1.3"])).expect("1.3 holds");
    build(
        "dam_break_2d",
        &set(&[dfsph, "walls.0.model=\"compliant\""]),
    )
    .expect("compliant walls have no boundary particles");
    // The paper's method has none in its pressure: its scene builds as shipped.
    build("dam_break_2d", &[]).expect("WCSPH at 1.5");
}
