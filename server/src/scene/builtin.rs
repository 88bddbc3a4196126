//! Scenes shipped inside the binary (the files under `server/scenes/`).

use super::error::{Place, SceneError};
use super::load::{LoadedScene, load_str};

/// `(name, source)` of every built-in scene.
pub const BUILTIN: &[(&str, &str)] = &[
    (
        "dam_break_2d",
        include_str!("../../scenes/dam_break_2d.toml"),
    ),
    (
        "dam_break_3d",
        include_str!("../../scenes/dam_break_3d.toml"),
    ),
    (
        "floating_ball",
        include_str!("../../scenes/floating_ball.toml"),
    ),
    ("tube_sphere", include_str!("../../scenes/tube_sphere.toml")),
    (
        "tank_at_rest_3d",
        include_str!("../../scenes/tank_at_rest_3d.toml"),
    ),
    (
        "haptic_default",
        include_str!("../../scenes/haptic_default.toml"),
    ),
    (
        "haptic_wcsph",
        include_str!("../../scenes/haptic_wcsph.toml"),
    ),
    (
        "channel_flow_2d",
        include_str!("../../scenes/channel_flow_2d.toml"),
    ),
    ("tube_flow", include_str!("../../scenes/tube_flow.toml")),
    ("probe_ball", include_str!("../../scenes/probe_ball.toml")),
];

/// Loads the built-in scene `name` with `overrides`.
pub fn builtin(name: &str, overrides: &[String]) -> Result<LoadedScene, SceneError> {
    let (_, source) =
        BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| SceneError::Invalid {
                file: format!("builtin:{name}"),
                place: Place::Default,
                key: "name".into(),
                message: format!(
                    "no built-in scene of that name; known: {}",
                    BUILTIN
                        .iter()
                        .map(|(n, _)| *n)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })?;
    load_str(source, &format!("builtin:{name}"), overrides)
}
