//! The `[haptics]` section ([`HapticsConfig`]): its timing and device
//! profile rules and the rule for device settings in a scene without a
//! probe.

use super::rules::{Breach, Inert, Targets};
use crate::haptics::proxy::HapticsConfig;

/// The proxy's timing: `stale_after ≥ 0`, `relax_time ≥ 0` (a negative
/// time constant makes the proxy's fade weight diverge).
pub(super) fn timing(config: &HapticsConfig) -> Option<Breach> {
    [
        ("haptics.stale_after", config.stale_after),
        ("haptics.relax_time", config.relax_time),
    ]
    .into_iter()
    .find(|(_, value)| !(value.is_finite() && *value >= 0.0))
    .map(|(key, value)| Breach {
        key: key.into(),
        limit: format!("must be finite and not negative, got {value} s"),
        holds: None,
    })
}

/// The device profile (`haptics.device`, `[haptics.profile]`): a known
/// name, or `"custom"` with a table of finite, positive limits.
pub(super) fn device_profile(config: &HapticsConfig) -> Option<Breach> {
    config.profile().err().map(|e| Breach {
        key: e.key(),
        limit: e.to_string(),
        holds: None,
    })
}

/// Whether the scene's source text writes a `[haptics]` section.
pub(super) fn written(source: &str) -> bool {
    toml::from_str::<toml::Table>(source).is_ok_and(|s| s.contains_key("haptics"))
}

/// A `[haptics]` section written in a scene without a probe: no device
/// can touch the scene, so its settings are never used.
pub(super) fn haptics_without_probe(t: &Targets) -> Vec<Inert> {
    if !t.haptics_written || t.probe {
        return Vec::new();
    }
    vec![Inert {
        key: "haptics".into(),
        message: "the device settings are never used: a device touches the scene through a \
                  probe and the scene has no `[probe]`; add one"
            .into(),
    }]
}
