//! Warnings for effects a scene asks for that have nothing to act on in
//! the built world (friction on walls with no fluid, gravity with nothing
//! to push, a probe with nothing to touch, ...).
//!
//! Every rule of [`RULES`] looks at the scene and at what the built world
//! holds ([`Targets`]) and names each key whose effect is inert, why, and
//! what would make it act. The scene still builds and runs: these are
//! warnings, printed by `simulate` and the daemon at start.

use super::load::{LoadedScene, line_of_key};
use super::schema::Scene;
use crate::sim::boundary::walls::{WallModel, WallSpec};
use crate::sim::world::World;

/// A key whose effect has nothing to act on.
struct Inert {
    /// Dotted key path as `--set` and the scene errors write it
    /// (`walls.1.mu_k`).
    key: String,
    /// Why it has no effect and what would give it one.
    message: String,
}

/// What the built world holds for the scene's effects to act on.
struct Targets<'a> {
    /// The scene as loaded (after overrides).
    scene: &'a Scene,
    /// The source text (before overrides): which sections are written.
    source: &'a str,
    /// The world has a fluid (`[fluid]`).
    fluid: bool,
    /// Per `[[walls]]` entry: it is in the world (has compliant surfaces
    /// or boundary particles) and there is fluid or a body to meet it.
    wall_acts: Vec<bool>,
    /// Per `[[fluid.blocks]]` entry: fluid particles lie inside its box.
    block_filled: Vec<bool>,
}

/// One check: the inert keys it finds.
type Rule = fn(&Targets<'_>) -> Vec<Inert>;

/// Every check, in the order its warnings are reported.
const RULES: &[Rule] = &[
    walls_with_nothing_to_contain,
    wall_friction_with_nothing_to_rub,
    wall_motion_with_nothing_to_move,
    empty_fluid_blocks,
    body_force_with_nothing_to_push,
    body_friction_without_fluid,
    body_released_after_end_time,
    probe_with_nothing_to_touch,
    haptics_without_probe,
];

/// The warnings for every effect of `loaded`'s scene that has nothing to
/// act on in `world`, each as `file:line: `key`: why, and what would make
/// it act` (the line is left out when the key is not written in the file).
pub(super) fn inert_effects<const D: usize>(loaded: &LoadedScene, world: &World<D>) -> Vec<String> {
    let targets = Targets::of(loaded, world);
    RULES
        .iter()
        .flat_map(|rule| rule(&targets))
        .map(|inert| match line_of_key(&loaded.source, &inert.key) {
            0 => format!("{}: `{}`: {}", loaded.origin, inert.key, inert.message),
            line => format!(
                "{}:{line}: `{}`: {}",
                loaded.origin, inert.key, inert.message
            ),
        })
        .collect()
}

impl<'a> Targets<'a> {
    fn of<const D: usize>(loaded: &'a LoadedScene, world: &World<D>) -> Self {
        let scene = &loaded.scene;
        let something = world.fluid.is_some() || !world.bodies.is_empty();
        let wall_acts = (0..scene.walls.len())
            .map(|i| {
                let compliant = world
                    .compliant
                    .as_ref()
                    .is_some_and(|c| c.wall_of.contains(&i));
                // Particle walls: their particles (fluid) or, for bodies,
                // their surfaces.
                let particles = world
                    .boundary
                    .as_ref()
                    .is_some_and(|b| b.wall.iter().any(|&w| usize::from(w) == i))
                    || world.particle_walls.iter().any(|(w, _)| *w == i);
                something && (compliant || particles)
            })
            .collect();
        // Carving moves a lattice point at most half a spacing, and lattice
        // points start half a spacing inside their block, so a block's
        // particles stay in its closed box.
        let block_filled = match (&scene.fluid, &world.fluid) {
            (Some(spec), Some(sph)) => spec
                .blocks
                .iter()
                .map(|b| {
                    let slack = 1e-3 * spec.spacing;
                    sph.particles.positions.iter().any(|x| {
                        (0..D).all(|k| {
                            let xk = f64::from(x[k]);
                            xk >= b.min[k] - slack && xk <= b.max[k] + slack
                        })
                    })
                })
                .collect(),
            _ => Vec::new(),
        };
        Self {
            scene,
            source: &loaded.source,
            fluid: world.fluid.is_some(),
            wall_acts,
            block_filled,
        }
    }

    /// `[[walls]]` entries with nothing to act on, with their index.
    fn idle_walls(&self) -> Vec<(usize, &'a WallSpec)> {
        let walls = &self.scene.walls;
        (0..walls.len())
            .filter(|&i| !self.wall_acts[i])
            .map(|i| (i, &walls[i]))
            .collect()
    }
}

/// What a scene lacks for a wall to act: fluid (and bodies) to contain.
fn wall_remedy(t: &Targets<'_>) -> &'static str {
    if !t.fluid && t.scene.bodies.is_empty() {
        "the scene has no `[fluid]` and no `[[bodies]]` for it to contain; \
         add a `[fluid]` with a block inside the wall"
    } else {
        "it has no surface in the world (a box with every face in `open_faces`?); \
         close a face or remove the wall"
    }
}

/// A wall (either model) that is not in the world or has no fluid or body
/// to meet.
fn walls_with_nothing_to_contain(t: &Targets<'_>) -> Vec<Inert> {
    t.idle_walls()
        .into_iter()
        .map(|(i, wall)| Inert {
            key: format!("walls.{i}"),
            message: format!(
                "wall `{}` has nothing to act on: {}",
                wall.name,
                wall_remedy(t)
            ),
        })
        .collect()
}

/// Coulomb friction (eq. 22, `mu_k > 0`) on a compliant wall with nothing
/// to act on.
fn wall_friction_with_nothing_to_rub(t: &Targets<'_>) -> Vec<Inert> {
    t.idle_walls()
        .into_iter()
        .filter(|(_, w)| w.model == WallModel::Compliant && w.material.mu_k > 0.0)
        .map(|(i, wall)| Inert {
            key: format!("walls.{i}.mu_k"),
            message: format!(
                "friction μ_k = {} of wall `{}` (eq. 22, on fluid sliding along the wall) \
                 has nothing to rub: {}",
                wall.material.mu_k,
                wall.name,
                wall_remedy(t)
            ),
        })
        .collect()
}

/// A moving compliant wall (`velocity`) with nothing to act on.
fn wall_motion_with_nothing_to_move(t: &Targets<'_>) -> Vec<Inert> {
    t.idle_walls()
        .into_iter()
        .filter(|(_, w)| {
            w.velocity
                .as_ref()
                .is_some_and(|v| v.iter().any(|&x| x != 0.0))
        })
        .map(|(i, wall)| Inert {
            key: format!("walls.{i}.velocity"),
            message: format!(
                "wall `{}` moves but pushes nothing: {}",
                wall.name,
                wall_remedy(t)
            ),
        })
        .collect()
}

/// A `[[fluid.blocks]]` box left without a particle by carving (every
/// lattice point behind a wall, inside a body or too close to one).
fn empty_fluid_blocks(t: &Targets<'_>) -> Vec<Inert> {
    t.block_filled
        .iter()
        .enumerate()
        .filter(|(_, filled)| !**filled)
        .map(|(i, _)| Inert {
            key: format!("fluid.blocks.{i}"),
            message: "holds no fluid particle: every lattice point lies behind a wall, inside \
                      a body or within half a spacing of one; move the block in front of the \
                      walls (on their fluid side) and clear of the bodies"
                .into(),
        })
        .collect()
}

/// Gravity or a body force with neither fluid nor a body that is ever
/// released to push (a probe is kinematic and does not count).
fn body_force_with_nothing_to_push(t: &Targets<'_>) -> Vec<Inert> {
    let movable = t.scene.bodies.iter().any(|b| b.hold_until.is_finite());
    if t.fluid || movable {
        return Vec::new();
    }
    let effects = &t.scene.effects;
    [
        ("effects.gravity", &effects.gravity),
        ("effects.body_force", &effects.body_force),
    ]
    .into_iter()
    .filter_map(|(key, value)| {
        let value = value.as_ref()?;
        value.iter().any(|&x| x != 0.0).then(|| Inert {
            key: key.into(),
            message: format!(
                "{value:?} m/s² pushes nothing: it accelerates fluid particles and released \
                 bodies, and the scene has {}; add a `[fluid]` or a `[[bodies]]` entry with \
                 a finite `hold_until` (a probe is kinematic and feels no body force)",
                if t.scene.bodies.is_empty() {
                    "neither"
                } else {
                    "no fluid and only bodies held for good (`hold_until = inf`)"
                }
            ),
        })
    })
    .collect()
}

/// Friction (`mu_k > 0`) on a body's surface with neither fluid to slide on
/// it nor a boundary-particle wall (which meets bodies with the body's own
/// material; compliant walls use theirs).
fn body_friction_without_fluid(t: &Targets<'_>) -> Vec<Inert> {
    let particle_wall_acts = t
        .scene
        .walls
        .iter()
        .zip(&t.wall_acts)
        .any(|(w, &acts)| acts && w.model == WallModel::Particles);
    if t.fluid || particle_wall_acts {
        return Vec::new();
    }
    t.scene
        .bodies
        .iter()
        .enumerate()
        .filter(|(_, b)| b.material.mu_k > 0.0)
        .map(|(i, body)| Inert {
            key: format!("bodies.{i}.mu_k"),
            message: format!(
                "friction μ_k = {} of body `{}` (eq. 22) acts on fluid sliding along its \
                 surface and on boundary-particle walls, and the scene has neither; add a \
                 `[fluid]`",
                body.material.mu_k, body.params.name
            ),
        })
        .collect()
}

/// A body held past `output.end_time`: `simulate` ends before it moves.
/// `hold_until = inf` (a force gauge held for good) is deliberate and not
/// reported.
fn body_released_after_end_time(t: &Targets<'_>) -> Vec<Inert> {
    let end = t.scene.output.end_time;
    t.scene
        .bodies
        .iter()
        .enumerate()
        .filter(|(_, b)| b.hold_until.is_finite() && b.hold_until >= end)
        .map(|(i, body)| Inert {
            key: format!("bodies.{i}.hold_until"),
            message: format!(
                "body `{}` is held until {} s, not before output.end_time = {end} s, so \
                 `simulate` ends before it moves; lower `hold_until` below {end} s or raise \
                 output.end_time (`hold_until = inf` holds it for good as a force gauge)",
                body.params.name, body.hold_until
            ),
        })
        .collect()
}

/// A probe with neither fluid nor bodies to press: it renders zero force.
fn probe_with_nothing_to_touch(t: &Targets<'_>) -> Vec<Inert> {
    if t.scene.probe.is_none() || t.fluid || !t.scene.bodies.is_empty() {
        return Vec::new();
    }
    vec![Inert {
        key: "probe".into(),
        message: "the probe touches nothing, so it renders zero force: it presses fluid \
                  particles and body surfaces, and the scene has neither; add a `[fluid]` or \
                  a `[[bodies]]` entry"
            .into(),
    }]
}

/// A `[haptics]` section written in a scene without a probe: no device
/// can touch the scene, so its settings are never used.
fn haptics_without_probe(t: &Targets<'_>) -> Vec<Inert> {
    let written = toml::from_str::<toml::Table>(t.source).is_ok_and(|s| s.contains_key("haptics"));
    if !written || t.scene.probe.is_some() {
        return Vec::new();
    }
    vec![Inert {
        key: "haptics".into(),
        message: "the device settings are never used: a device touches the scene through a \
                  probe and the scene has no `[probe]`; add one"
            .into(),
    }]
}

#[cfg(test)]
mod tests {
    use super::super::{BUILTIN, build, builtin, load_str};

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
            super::super::AnyWorld::Two(w) => w.warnings,
            super::super::AnyWorld::Three(w) => w.warnings,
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
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes");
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
                super::super::AnyWorld::Two(w) => w.warnings,
                super::super::AnyWorld::Three(w) => w.warnings,
            };
            assert!(warnings.is_empty(), "{name}: {warnings:#?}");
        }
    }
}
