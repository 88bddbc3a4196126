//! The registry of every section's rules: the stability limits checked
//! before a world runs and the inert-effect warnings reported once it is
//! built, each listed in the order it is checked or reported. A new
//! effect's module registers its rules here (see `scene/rules.rs`).

use super::error::{SceneError, invalid, located};
use super::load::LoadedScene;
use super::rules::{Breach, Inert, Limits, Targets};
use super::schema::Scene;
use super::{bodies, effects, fluid, haptics, probe, solver, walls};
use crate::sim::world::World;

/// One stability rule: the breach it finds in the scene, if any.
type StabilityRule = fn(&Scene, &Limits) -> Option<Breach>;

/// Every stability rule, in the order they are checked; the first breach
/// is the scene's error. Each rule guards the keys in its comment.
const STABILITY_RULES: &[StabilityRule] = &[
    // solver.method with bodies
    |s, _| bodies::need_explicit_fluid(&s.bodies, s.solver.method),
    // solver.dt_min
    |s, _| solver::dt_min_within_dt_max(&s.solver),
    // solver.h_over_spacing with DFSPH's boundary particles
    |s, _| {
        let boundary = walls::any_particle_wall(&s.walls) || s.probe.is_some();
        solver::dfsph_boundary_within_reach(&s.solver, boundary)
    },
    // haptics.stale_after, haptics.relax_time
    |s, _| haptics::timing(&s.haptics),
    // haptics.device, haptics.profile.*
    |s, _| haptics::device_profile(&s.haptics),
    // probe.material.{k_s, b_s} on body vertices
    |s, l| probe::on_bodies(s.probe.as_ref(), l),
    // walls.N.{k_s, b_s} on body vertices
    |s, l| walls::compliant_on_bodies(&s.walls, l),
    // bodies.N.{k_s, b_s} on boundary-particle walls
    |s, l| bodies::on_particle_walls(&s.bodies, walls::any_particle_wall(&s.walls), l),
    // walls.N.{k_s, b_s} on fluid particles
    |s, l| walls::compliant_on_fluid(&s.walls, l),
    // probe.material.{k_s, b_s} on fluid particles
    |s, l| probe::on_fluid(s.probe.as_ref(), l),
    // bodies.N.{k_s, b_s} on fluid particles (reduced mass)
    |s, l| bodies::on_fluid(&s.bodies, l),
    // effects.gravity or effects.body_force
    |s, l| effects::acceleration_within_step(&s.effects, l),
    // solver.sound_speed from above
    |_, l| fluid::sound_speed_within_step(l),
    // solver.sound_speed from below
    |s, l| fluid::sound_speed_subsonic(s.fluid.as_ref(), s.effects.gravity.as_deref(), l),
    // solver.cfl, or solver.alpha at 0 (WCSPH's sound waves damped)
    |s, l| solver::sound_waves_damped(&s.solver, l),
];

/// One inert-effect rule: the inert keys it finds.
type InertRule = fn(&Scene, &Targets) -> Vec<Inert>;

/// Every inert-effect rule, in the order its warnings are reported.
const INERT_RULES: &[InertRule] = &[
    |s, t| walls::walls_with_nothing_to_contain(&s.walls, t),
    |s, t| walls::wall_friction_with_nothing_to_rub(&s.walls, t),
    |s, t| walls::wall_motion_with_nothing_to_move(&s.walls, t),
    |_, t| fluid::empty_fluid_blocks(t),
    |s, t| effects::body_force_with_nothing_to_push(&s.effects, t),
    |s, t| bodies::body_friction_without_fluid(&s.bodies, t),
    |s, _| bodies::body_released_after_end_time(&s.bodies, s.output.end_time),
    |_, t| probe::probe_with_nothing_to_touch(t),
    |_, t| haptics::haptics_without_probe(t),
];

/// Rejects, before anything runs, a scene whose explicit integration would
/// need a step below `solver.dt_min` or could not be stable at any step, or
/// at the step it takes: the first breach of [`STABILITY_RULES`], naming
/// the key, the limit it breaks and the value that would hold.
pub(super) fn check_stability_limits<const D: usize>(
    loaded: &LoadedScene,
    world: &World<D>,
) -> Result<(), SceneError> {
    let p = &loaded.scene.solver;
    let limits = Limits::of(world, p.dt_min, f64::from(p.cfl));
    match STABILITY_RULES
        .iter()
        .find_map(|rule| rule(&loaded.scene, &limits))
    {
        Some(breach) => Err(invalid(loaded.text(), &breach.key, breach.message())),
        None => Ok(()),
    }
}

/// The warnings for every effect of `loaded`'s scene that has nothing to
/// act on in `world`, each as `file:line:column: `key`: why, and what would
/// make it act` (see [`located`]).
pub(super) fn inert_effects<const D: usize>(loaded: &LoadedScene, world: &World<D>) -> Vec<String> {
    let targets = targets(loaded, world);
    INERT_RULES
        .iter()
        .flat_map(|rule| rule(&loaded.scene, &targets))
        .map(|inert| {
            let place = loaded.places.place(&inert.key);
            located(&loaded.origin, &place, &inert.key, &inert.message)
        })
        .collect()
}

/// What `world` holds for the effects of `loaded`'s scene to act on.
fn targets<const D: usize>(loaded: &LoadedScene, world: &World<D>) -> Targets {
    let scene = &loaded.scene;
    let wall_acts = walls::wall_acts(scene.walls.len(), world);
    Targets {
        fluid: world.fluid.is_some(),
        bodies: !scene.bodies.is_empty(),
        movable_bodies: bodies::any_movable(&scene.bodies),
        probe: scene.probe.is_some(),
        haptics_written: haptics::written(&loaded.source),
        particle_wall_acts: walls::particle_wall_acts(&scene.walls, &wall_acts),
        wall_acts,
        block_filled: fluid::blocks_filled(scene.fluid.as_ref(), world),
    }
}

#[cfg(test)]
mod tests {
    use super::super::{AnyWorld, BUILTIN, build, builtin, load_str};

    /// A 2D tank of water at rest: fluid, gravity, one compliant box.
    const TANK_2D: &str = r#"
name = "tank"
dimension = 2
[fluid]
spacing = 0.01
[[fluid.blocks]]
min = [0.0, 0.0]
max = [0.1, 0.05]
[effects]
gravity = [0.0, -9.81]
[[walls]]
name = "tank"
kind = "box"
min = [0.0, 0.0]
max = [0.1, 0.1]
open_faces = ["+y"]
"#;

    /// A 3D ball alone (no fluid).
    const BALL_3D: &str = r#"
name = "ball"
dimension = 3
[solver]
dt_max = 1.0e-3
[[bodies]]
name = "ball"
radius = 0.04
subdivision = 1
mass = 0.1
"#;

    /// The warnings of `source` with `overrides`.
    fn warnings(source: &str, overrides: &[&str]) -> Vec<String> {
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let loaded = load_str(source, "t.toml", &overrides).expect("test scene loads");
        match build(&loaded).expect("test scene builds") {
            AnyWorld::Two(w) => w.warnings,
            AnyWorld::Three(w) => w.warnings,
        }
    }

    /// The one warning naming `key` (asserts there is exactly one).
    fn warning_on<'a>(all: &'a [String], key: &str) -> &'a str {
        let named: Vec<&String> = all
            .iter()
            .filter(|w| w.contains(&format!("`{key}`:")))
            .collect();
        assert_eq!(named.len(), 1, "one warning on `{key}` in {all:#?}");
        named[0]
    }

    /// `TANK_2D` without its fluid (gravity and the wall kept).
    fn tank_without_fluid() -> String {
        let start = TANK_2D.find("[fluid]").unwrap();
        let end = TANK_2D.find("[effects]").unwrap();
        format!("{}{}", &TANK_2D[..start], &TANK_2D[end..])
    }

    #[test]
    fn the_test_tank_has_no_inert_effect() {
        assert_eq!(warnings(TANK_2D, &[]), Vec::<String>::new());
    }

    #[test]
    fn walls_without_fluid_or_bodies_are_named() {
        let all = warnings(&tank_without_fluid(), &[]);
        let w = warning_on(&all, "walls.0");
        assert!(w.starts_with("t.toml:"), "{w}");
        assert!(w.contains("wall `tank` has nothing to act on"), "{w}");
        assert!(w.contains("add a `[fluid]`"), "{w}");
    }

    #[test]
    fn boundary_particle_walls_without_fluid_are_named() {
        let all = warnings(&tank_without_fluid(), &["walls.0.model=particles"]);
        assert!(warning_on(&all, "walls.0").contains("wall `tank`"));
    }

    #[test]
    fn walls_beside_bodies_without_fluid_act_on_the_bodies() {
        let source = format!(
            "{BALL_3D}[[walls]]\nname = \"floor\"\nkind = \"plane\"\npoint = [0, 0, -0.1]\nnormal = [0, 0, 1]\nhalf_size = 0.2\n"
        );
        for model in ["compliant", "particles"] {
            let all = warnings(&source, &[&format!("walls.0.model={model}")]);
            assert!(
                all.iter().all(|w| !w.contains("`walls.0`")),
                "{model}: {all:#?}"
            );
        }
        // Body friction acts on the boundary-particle floor.
        let all = warnings(&source, &["walls.0.model=particles", "bodies.0.mu_k=0.3"]);
        assert!(all.iter().all(|w| !w.contains("bodies.0.mu_k")), "{all:#?}");
    }

    #[test]
    fn box_with_every_face_open_is_named() {
        let source = TANK_2D.replace(
            "open_faces = [\"+y\"]",
            "open_faces = [\"-x\", \"+x\", \"-y\", \"+y\"]",
        );
        let all = warnings(&source, &[]);
        let w = warning_on(&all, "walls.0");
        assert!(w.contains("no surface in the world"), "{w}");
    }

    #[test]
    fn wall_friction_with_nothing_to_rub_names_mu_k() {
        let all = warnings(&tank_without_fluid(), &["walls.0.mu_k=0.5"]);
        let w = warning_on(&all, "walls.0.mu_k");
        assert!(w.contains("friction μ_k = 0.5 of wall `tank`"), "{w}");
        // With fluid the same friction acts.
        assert!(warnings(TANK_2D, &["walls.0.mu_k=0.5"]).is_empty());
    }

    #[test]
    fn moving_wall_with_nothing_to_move_names_velocity() {
        let source = "name = \"t\"\ndimension = 2\n[[walls]]\nname = \"piston\"\nkind = \"plane\"\npoint = [0, 0]\nnormal = [1, 0]\nhalf_size = 0.1\nvelocity = [0.5, 0]\n";
        let all = warnings(source, &[]);
        let w = warning_on(&all, "walls.0.velocity");
        assert!(w.starts_with("t.toml:9:"), "{w}");
        assert!(w.contains("wall `piston` moves but pushes nothing"), "{w}");
    }

    #[test]
    fn fluid_block_carved_empty_is_named() {
        // A second block wholly below the tank floor: every lattice point
        // lies behind the floor and is left out.
        let source = TANK_2D.replace(
            "[effects]",
            "[[fluid.blocks]]\nmin = [0.02, -0.05]\nmax = [0.08, -0.02]\n[effects]",
        );
        let all = warnings(&source, &[]);
        let w = warning_on(&all, "fluid.blocks.1");
        assert!(w.contains("holds no fluid particle"), "{w}");
        assert!(
            !all.iter().any(|w| w.contains("`fluid.blocks.0`")),
            "{all:#?}"
        );
    }

    #[test]
    fn an_obstacle_of_planes_names_what_each_plane_carved_far_from_its_segment() {
        // A 0.1 × 0.2 m column at 1 cm (200 points) beside a square
        // obstacle [0.2, 0.3] × [0, 0.05] made of outward planes. The left
        // face (x = 0.2, normal −x) has the column in front; the top face
        // (y = 0.05, normal +y) carves the column's 5 lowest rows, 10.5 to
        // 20 cm from its segment.
        let source = TANK_2D
            .replace("max = [0.1, 0.05]", "max = [0.1, 0.2]")
            .replace("max = [0.1, 0.1]", "max = [0.5, 0.3]")
            + r#"
[[walls]]
name = "left"
kind = "plane"
point = [0.2, 0.025]
normal = [-1.0, 0.0]
half_size = 0.025
[[walls]]
name = "top"
kind = "plane"
point = [0.25, 0.05]
normal = [0.0, 1.0]
half_size = 0.05
"#;
        let all = warnings(&source, &[]);
        let w = warning_on(&all, "walls.2");
        assert!(
            w.contains("wall `top` (plane) removed 50 of block 0's 200 lattice points, 50 of them more than 3 spacings"),
            "{w}"
        );
        assert!(w.contains("infinite extension"), "{w}");
        assert!(!all.iter().any(|w| w.contains("`walls.1`")), "{all:#?}");
        assert!(!all.iter().any(|w| w.contains("`walls.0`")), "{all:#?}");
        let loaded = load_str(&source, "t.toml", &[]).unwrap();
        let AnyWorld::Two(world) = build(&loaded).unwrap() else {
            panic!("2D")
        };
        let fluid = world.fluid.as_ref().unwrap();
        assert!((fluid.volume() - 0.015).abs() < 1e-6, "{}", fluid.volume());
        assert!((fluid.block_volume - 0.02).abs() < 1e-6);
        // The tank alone carves nothing.
        assert!(warnings(TANK_2D, &[]).is_empty());
    }

    #[test]
    fn gravity_and_body_force_with_nothing_to_push_are_named() {
        let source =
            tank_without_fluid().replace("[[walls]]", "body_force = [1.0, 0.0]\n[[walls]]");
        let all = warnings(&source, &[]);
        assert!(warning_on(&all, "effects.gravity").contains("pushes nothing"));
        assert!(warning_on(&all, "effects.body_force").contains("pushes nothing"));
        // A zero vector is no effect at all, so no warning.
        let all = warnings(&source, &["effects.body_force=[0.0, 0.0]"]);
        assert!(
            !all.iter().any(|w| w.contains("`effects.body_force`")),
            "{all:#?}"
        );
    }

    #[test]
    fn gravity_on_a_released_body_acts_and_on_a_held_one_does_not() {
        let with_gravity = format!("{BALL_3D}\n[effects]\ngravity = [0.0, 0.0, -9.81]\n");
        assert!(warnings(&with_gravity, &[]).is_empty());
        let all = warnings(&with_gravity, &["bodies.0.hold_until=inf"]);
        let w = warning_on(&all, "effects.gravity");
        assert!(w.contains("only bodies held for good"), "{w}");
    }

    #[test]
    fn body_friction_without_fluid_names_mu_k() {
        let all = warnings(BALL_3D, &["bodies.0.mu_k=0.3"]);
        let w = warning_on(&all, "bodies.0.mu_k");
        assert!(w.contains("friction μ_k = 0.3 of body `ball`"), "{w}");
    }

    #[test]
    fn body_held_past_end_time_names_hold_until() {
        let all = warnings(BALL_3D, &["bodies.0.hold_until=2.0", "output.end_time=1.5"]);
        let w = warning_on(&all, "bodies.0.hold_until");
        assert!(
            w.contains("held until 2 s, not before output.end_time = 1.5 s"),
            "{w}"
        );
        assert!(warnings(BALL_3D, &["bodies.0.hold_until=1.0", "output.end_time=1.5"]).is_empty());
        assert!(warnings(BALL_3D, &["bodies.0.hold_until=inf"]).is_empty());
    }

    #[test]
    fn probe_with_nothing_to_touch_is_named() {
        let source = "name = \"t\"\ndimension = 3\n[probe]\nrest_position = [0, 0, 0.1]\n";
        let all = warnings(source, &[]);
        let w = warning_on(&all, "probe");
        assert!(w.starts_with("t.toml:3:"), "{w}");
        assert!(w.contains("renders zero force"), "{w}");
        let with_ball = format!("{BALL_3D}[probe]\nrest_position = [0, 0, 0.1]\n");
        assert!(warnings(&with_ball, &[]).is_empty());
    }

    #[test]
    fn haptics_without_probe_is_named() {
        let source = format!("{BALL_3D}[haptics]\ndevice = \"phantom_omni\"\n");
        let all = warnings(&source, &[]);
        let w = warning_on(&all, "haptics");
        assert!(w.contains("no `[probe]`"), "{w}");
    }

    #[test]
    fn shipped_and_builtin_scenes_have_no_warning() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        let mut files: Vec<(String, String)> = std::fs::read_dir(&dir)
            .expect("scenes/ is readable")
            .map(|e| e.expect("scenes/ entry").path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .map(|p| {
                let name = p.file_stem().unwrap().to_string_lossy().into_owned();
                (name, std::fs::read_to_string(&p).expect("scene file reads"))
            })
            .collect();
        files.sort();
        let mut shipped: Vec<(String, String)> = BUILTIN
            .iter()
            .map(|(n, s)| (n.to_string(), s.to_string()))
            .collect();
        shipped.sort();
        // Every file under scenes/ is a built-in with the same text, so
        // building the built-ins checks both.
        assert_eq!(files, shipped, "scenes/*.toml and BUILTIN differ");
        for (name, _) in BUILTIN {
            let loaded = builtin(name, &[]).expect("built-in loads");
            let warnings = match build(&loaded).expect("built-in builds") {
                AnyWorld::Two(w) => w.warnings,
                AnyWorld::Three(w) => w.warnings,
            };
            assert!(warnings.is_empty(), "{name}: {warnings:#?}");
        }
    }
}
