//! A refused scene value names where its key is written, from the TOML
//! parser's spans: inside an inline table, in the second of two
//! `[[walls]]` blocks, or in the `--set` that gave it; a wall name used twice
//! or unfit for a file name (issue 14, item 8).

use sphaptic_server::scene::{self, Place, SceneError};
use sphaptic_server::sim::boundary::compliant::STABLE_DT_SAFETY;

/// The shipped WCSPH haptic scene, whose probe material is an inline table
/// on line 46: `material = { k_s = 600.0, b_s = 0.1 }`.
const WCSPH: &str = include_str!("../../server/scenes/haptic_wcsph.toml");

/// A probe stiffness four times the contact limit at the default `dt_min`.
fn too_stiff() -> f64 {
    4.0 * 1e-3 * (2.0 * STABLE_DT_SAFETY / 1e-6).powi(2)
}

/// The place, key and text of the error building `source` with `set`.
fn refused(source: &str, set: &[String]) -> (Place, String, String) {
    let loaded = scene::load_str(source, "s.toml", set).expect("loads");
    match scene::build(&loaded) {
        Err(e @ SceneError::Invalid { .. }) => {
            let text = e.to_string();
            let SceneError::Invalid { place, key, .. } = e else {
                unreachable!()
            };
            (place, key, text)
        }
        Err(e) => panic!("not a value error: {e}"),
        Ok(_) => panic!("{set:?} was accepted"),
    }
}

#[test]
fn a_key_inside_an_inline_table_names_its_own_line_and_column() {
    let source = WCSPH.replace(
        "material = { k_s = 600.0",
        &format!("material = {{ k_s = {}", too_stiff()),
    );
    let (place, key, text) = refused(&source, &[]);
    assert_eq!(key, "probe.material.k_s");
    assert_eq!(
        place,
        Place::Written {
            line: 46,
            column: 14
        }
    );
    assert!(
        text.starts_with("s.toml:46:14: `probe.material.k_s`"),
        "{text}"
    );
}

#[test]
fn a_key_given_by_set_names_the_override_instead_of_a_line() {
    let arg = format!("probe.material.k_s={}", too_stiff());
    let (place, key, text) = refused(WCSPH, std::slice::from_ref(&arg));
    assert_eq!(key, "probe.material.k_s");
    assert_eq!(place, Place::Set(arg.clone()));
    assert!(
        text.starts_with(&format!("s.toml (from --set {arg}): `probe.material.k_s`:")),
        "{text}"
    );
}

#[test]
fn an_error_on_the_second_wall_names_the_second_walls_block() {
    let source = "name = \"two\"\ndimension = 2\n[fluid]\nspacing = 0.01\n[[fluid.blocks]]\nmin = [0.0, 0.0]\nmax = [0.1, 0.1]\n[[walls]]\nname = \"floor\"\nkind = \"box\"\nmin = [-0.1, -0.1]\nmax = [0.3, 0.3]\n[[walls]]\nname = \"lid\"\nkind = \"box\"\nmin = [-0.1, -0.1]\nmax = [0.3, 0.3, 0.3]\n";
    let (place, key, text) = refused(source, &[]);
    assert_eq!(key, "walls.1");
    assert_eq!(
        place,
        Place::Written {
            line: 13,
            column: 1
        }
    );
    assert!(text.starts_with("s.toml:13:1: `walls.1`"), "{text}");
}

#[test]
fn a_wall_name_used_twice_or_not_a_file_name_is_refused_on_its_line() {
    let two = |second: &str| {
        format!(
            "name = \"two\"\ndimension = 2\n[fluid]\nspacing = 0.01\n[[fluid.blocks]]\nmin = [0.0, 0.0]\nmax = [0.1, 0.1]\n[[walls]]\nname = \"floor\"\nkind = \"box\"\nmin = [-0.1, -0.1]\nmax = [0.3, 0.3]\n[[walls]]\nname = \"{second}\"\nkind = \"box\"\nmin = [-0.2, -0.2]\nmax = [0.4, 0.4]\n"
        )
    };
    for (second, says) in [
        ("floor", "already the name of walls.0"),
        ("../lid", "'.'"),
        ("", "non-empty"),
    ] {
        let (place, key, text) = refused(&two(second), &[]);
        assert_eq!(key, "walls.1.name", "{second:?}");
        assert_eq!(
            place,
            Place::Written {
                line: 14,
                column: 1
            },
            "{second:?}"
        );
        assert!(text.starts_with("s.toml:14:1: `walls.1.name`"), "{text}");
        assert!(text.contains(says), "{second:?}: {text}");
    }
}

/// The shipped WCSPH scene with `device = "custom"` and a
/// `[haptics.profile]` table (lines 51-56) whose stiffness is `stiffness`.
fn custom_profile(stiffness: &str) -> String {
    WCSPH.replace(
        "device = \"phantom_omni\"\n",
        &format!(
            "device = \"custom\"\n\n[haptics.profile]\nmax_force = 7.9\nmax_force_rate = 1580.0\n\
             max_stiffness = {stiffness}\nmax_damping = 12.0\nworkspace_radius = 0.05\n"
        ),
    )
}

#[test]
fn a_custom_device_profile_is_built_and_its_bad_values_name_their_lines() {
    let loaded = scene::load_str(&custom_profile("2500.0"), "s.toml", &[]).expect("loads");
    let profile = loaded.scene.haptics.profile().expect("a usable profile");
    assert_eq!(
        (profile.name, profile.max_force, profile.max_stiffness),
        ("custom", 7.9, 2500.0)
    );
    scene::build(&loaded).expect("builds");

    for bad in ["-2500.0", "0.0", "nan", "inf"] {
        let (place, key, text) = refused(&custom_profile(bad), &[]);
        assert_eq!(key, "haptics.profile.max_stiffness", "{bad}");
        assert_eq!(
            place,
            Place::Written {
                line: 54,
                column: 1
            },
            "{bad}"
        );
        assert!(
            text.starts_with("s.toml:54:1: `haptics.profile.max_stiffness`")
                && text.contains("must be finite and positive"),
            "{text}"
        );
    }

    // `custom` without the table, and the table with a named device.
    let bare = WCSPH.replace("device = \"phantom_omni\"", "device = \"custom\"");
    let (place, key, text) = refused(&bare, &[]);
    assert_eq!(key, "haptics.device");
    assert_eq!(
        place,
        Place::Written {
            line: 49,
            column: 1
        }
    );
    assert!(text.contains("needs a [haptics.profile] table"), "{text}");
    let named = custom_profile("2500.0").replace("device = \"custom\"", "device = \"omega3\"");
    let (_, key, text) = refused(&named, &[]);
    assert_eq!(key, "haptics.profile");
    assert!(
        text.contains("used only with device = \"custom\""),
        "{text}"
    );
    let (_, key, text) = refused(&WCSPH.replace("\"phantom_omni\"", "\"sigma7\""), &[]);
    assert_eq!(key, "haptics.device");
    assert!(text.contains("unknown haptic device `sigma7`"), "{text}");
}
