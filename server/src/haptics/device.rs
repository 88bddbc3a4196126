//! Capabilities of the supported haptic devices: how much force, stiffness
//! and damping each can render, how fast its force may change and how far it
//! reaches.
//!
//! Sources, per device:
//! - Phantom Omni / 3D Systems Touch: 3D Systems "Touch" (formerly SensAble
//!   Phantom Omni) specification sheet: max exertable force 3.3 N at nominal
//!   position, stiffness X 1.26, Y 2.31, Z 1.02 N/mm, workspace
//!   160 W × 120 H × 70 D mm.
//! - Novint Falcon: Novint's product page gives force "over 2 lb" (≈ 8.9 N)
//!   and a 4 × 4 × 4 inch (≈ 0.1 m) workspace; Novint publishes no stiffness
//!   or damping, so those are CHAI3D 3.2's Falcon specification
//!   (`CDeltaDevices.cpp`: 8 N, 3000 N/m, 20 N·s/m, workspace radius 0.04 m).
//! - Force Dimension omega.3: Force Dimension's omega.3 data sheet: force
//!   12.0 N continuous, closed-loop stiffness 14.5 N/mm, translation workspace
//!   ∅ 160 × 110 mm. CHAI3D 3.2 lists the omega.3 at 12 N, a conservative
//!   5000 N/m, 30 N·s/m and radius 0.075 m.
//!
//! Values no manufacturer publishes (the Omni's damping limit and every
//! device's force-rate limit) are estimates and say so on the constructor.
//!
//! A device none of these fits is stated in the scene
//! (`device = "custom"` with a `[haptics.profile]` table, [`ProfileTable`])
//! or by the client in every pose ([`DeviceLimits`]); the server renders
//! within the stricter of the two ([`DeviceProfile::stricter`]).

use serde::Deserialize;
use sphaptic_proto::DeviceLimits;

/// What a haptic device can render. The proxy clamps its output to these
/// limits and sizes its default coupling from them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviceProfile {
    /// Profile name, one of [`DeviceProfile::NAMES`], or
    /// [`DeviceProfile::CUSTOM`].
    pub name: &'static str,
    /// Largest force magnitude the device may be asked to render (N).
    pub max_force: f64,
    /// Largest stiffness the device renders stably at 1 kHz (N/m).
    pub max_stiffness: f64,
    /// Largest viscous damping the device renders stably (N·s/m); bounds the
    /// passivity controller's added damping.
    pub max_damping: f64,
    /// Largest change of the force magnitude per second (N/s); the proxy's
    /// output changes by at most `max_force_rate · dt` per tick.
    pub max_force_rate: f64,
    /// Radius of the region the device's handle reaches around its
    /// workspace centre (m), in CHAI3D's convention (about half the largest
    /// workspace extent).
    pub workspace_radius: f64,
}

/// Time the force-rate limit allows to go from zero to `max_force` (s).
/// An estimate: long enough to remove single-tick steps (a new contact
/// model, a clamp releasing), short enough (5 ticks at 1 kHz) that contact
/// onset still feels crisp.
const FORCE_RAMP_TIME: f64 = 0.005;

/// The `[haptics.profile]` table of a scene with `device = "custom"`: a
/// device's limits as its user states them (every key required; each
/// finite and positive, see [`ProfileTable::breach`]).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileTable {
    /// [`DeviceProfile::max_force`] (N).
    pub max_force: f64,
    /// [`DeviceProfile::max_force_rate`] (N/s).
    pub max_force_rate: f64,
    /// [`DeviceProfile::max_stiffness`] (N/m).
    pub max_stiffness: f64,
    /// [`DeviceProfile::max_damping`] (N·s/m).
    pub max_damping: f64,
    /// [`DeviceProfile::workspace_radius`] (m).
    pub workspace_radius: f64,
}

impl ProfileTable {
    /// The first key (in table order) whose value is not finite and
    /// positive, with that value.
    pub fn breach(&self) -> Option<(&'static str, f64)> {
        [
            ("max_force", self.max_force),
            ("max_force_rate", self.max_force_rate),
            ("max_stiffness", self.max_stiffness),
            ("max_damping", self.max_damping),
            ("workspace_radius", self.workspace_radius),
        ]
        .into_iter()
        .find(|(_, v)| !(v.is_finite() && *v > 0.0))
    }
}

impl DeviceProfile {
    /// Names accepted by [`DeviceProfile::by_name`].
    pub const NAMES: &[&str] = &["phantom_omni", "novint_falcon", "omega3"];
    /// Name of a profile stated in the scene's `[haptics.profile]`.
    pub const CUSTOM: &str = "custom";

    /// The profile a scene states in `[haptics.profile]` (check
    /// [`ProfileTable::breach`] first).
    pub fn custom(table: &ProfileTable) -> Self {
        Self {
            name: Self::CUSTOM,
            max_force: table.max_force,
            max_force_rate: table.max_force_rate,
            max_stiffness: table.max_stiffness,
            max_damping: table.max_damping,
            workspace_radius: table.workspace_radius,
        }
    }

    /// This profile with each of `limits` (a client's own, `docs/protocol.md`,
    /// "Device limits") that is stricter taking its place: the minimum of
    /// the two, limit by limit. Name and workspace radius stay this
    /// profile's.
    pub fn stricter(&self, limits: &DeviceLimits) -> Self {
        Self {
            max_force: self.max_force.min(limits.max_force),
            max_force_rate: self.max_force_rate.min(limits.max_force_rate),
            max_stiffness: self.max_stiffness.min(limits.max_stiffness),
            max_damping: self.max_damping.min(limits.max_damping),
            ..*self
        }
    }

    /// Phantom Omni / 3D Systems Touch class.
    ///
    /// Max force 3.3 N and workspace from the Touch specification sheet;
    /// stiffness is the sheet's weakest axis (Z, 1.02 N/mm) so the limit holds
    /// in every direction. The damping limit (5 N·s/m) is an estimate: the
    /// sheet gives none and OpenHaptics reports it only at run time.
    /// Workspace radius 0.08 m is half the 160 mm width.
    pub fn phantom_omni() -> Self {
        let max_force = 3.3;
        Self {
            name: "phantom_omni",
            max_force,
            max_stiffness: 1.02e3,
            max_damping: 5.0,
            max_force_rate: max_force / FORCE_RAMP_TIME,
            workspace_radius: 0.08,
        }
    }

    /// Novint Falcon.
    ///
    /// Max force 8.9 N (Novint: "over 2 lb"); stiffness 3000 N/m, damping
    /// 20 N·s/m and workspace radius 0.04 m from CHAI3D 3.2's Falcon
    /// specification (Novint publishes none of them).
    pub fn novint_falcon() -> Self {
        let max_force = 8.9;
        Self {
            name: "novint_falcon",
            max_force,
            max_stiffness: 3.0e3,
            max_damping: 20.0,
            max_force_rate: max_force / FORCE_RAMP_TIME,
            workspace_radius: 0.04,
        }
    }

    /// Force Dimension omega.3.
    ///
    /// Max force 12 N and stiffness 14.5 N/mm from the omega.3 data sheet;
    /// damping 30 N·s/m and workspace radius 0.075 m from CHAI3D 3.2.
    pub fn omega3() -> Self {
        let max_force = 12.0;
        Self {
            name: "omega3",
            max_force,
            max_stiffness: 14.5e3,
            max_damping: 30.0,
            max_force_rate: max_force / FORCE_RAMP_TIME,
            workspace_radius: 0.075,
        }
    }

    /// The profile called `name` (one of [`DeviceProfile::NAMES`]), if any.
    pub fn by_name(name: &str) -> Option<Self> {
        match name {
            "phantom_omni" => Some(Self::phantom_omni()),
            "novint_falcon" => Some(Self::novint_falcon()),
            "omega3" => Some(Self::omega3()),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_name_resolves_to_a_profile_of_that_name() {
        for name in DeviceProfile::NAMES {
            let profile = DeviceProfile::by_name(name).expect("listed name resolves");
            assert_eq!(profile.name, *name);
            assert!(profile.max_force > 0.0 && profile.max_stiffness > 0.0);
            assert!(profile.max_damping > 0.0 && profile.max_force_rate > 0.0);
            assert!(profile.workspace_radius > 0.0);
        }
        assert_eq!(DeviceProfile::by_name("joystick"), None);
    }

    #[test]
    fn force_limits_match_the_published_specifications() {
        assert_eq!(DeviceProfile::phantom_omni().max_force, 3.3);
        assert_eq!(DeviceProfile::novint_falcon().max_force, 8.9);
        assert_eq!(DeviceProfile::omega3().max_force, 12.0);
        assert_eq!(DeviceProfile::omega3().max_stiffness, 14.5e3);
    }

    #[test]
    fn stricter_takes_the_smaller_of_each_limit() {
        let omni = DeviceProfile::phantom_omni();
        let client = DeviceLimits {
            max_force: 1.5,
            max_force_rate: 1e4,
            max_stiffness: 800.0,
            max_damping: 8.0,
        };
        let s = omni.stricter(&client);
        assert_eq!(s.name, "phantom_omni");
        assert_eq!(s.max_force, 1.5);
        assert_eq!(s.max_force_rate, omni.max_force_rate); // 660 N/s < 1e4
        assert_eq!(s.max_stiffness, 800.0);
        assert_eq!(s.max_damping, omni.max_damping); // 5 < 8
        assert_eq!(s.workspace_radius, omni.workspace_radius);
        let looser = DeviceLimits {
            max_force: 100.0,
            max_force_rate: 1e6,
            max_stiffness: 1e6,
            max_damping: 1e3,
        };
        assert_eq!(omni.stricter(&looser), omni);
    }

    #[test]
    fn a_custom_table_names_its_first_bad_key() {
        let table = ProfileTable {
            max_force: 7.9,
            max_force_rate: 1580.0,
            max_stiffness: 2500.0,
            max_damping: 12.0,
            workspace_radius: 0.05,
        };
        assert_eq!(table.breach(), None);
        let p = DeviceProfile::custom(&table);
        assert_eq!(
            (p.name, p.max_force, p.max_stiffness),
            ("custom", 7.9, 2500.0)
        );
        let bad = ProfileTable {
            max_stiffness: -1.0,
            max_damping: f64::NAN,
            ..table
        };
        assert_eq!(bad.breach(), Some(("max_stiffness", -1.0)));
    }
}
