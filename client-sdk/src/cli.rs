//! Command-line flags shared by `sphaptic-probe` and `sphaptic-bench`.

use clap::Args;
use sphaptic_proto::DeviceLimits;

use crate::ClientBuilder;

/// The device's own limits, stated to the server in every pose
/// (`--max-force`, `--max-force-rate`, `--max-stiffness`, `--max-damping`).
/// Each is optional; with none given no limits are stated and the scene's
/// device profile alone applies.
#[derive(Args, Debug, Clone, Copy, Default)]
pub struct DeviceLimitArgs {
    /// Device's largest force magnitude (N), stated to the server.
    #[arg(long)]
    pub max_force: Option<f64>,
    /// Device's largest change of force magnitude per second (N/s), stated to the server.
    #[arg(long)]
    pub max_force_rate: Option<f64>,
    /// Device's largest stiffness rendered stably (N/m), stated to the server.
    #[arg(long)]
    pub max_stiffness: Option<f64>,
    /// Device's largest viscous damping rendered stably (N·s/m), stated to the server.
    #[arg(long)]
    pub max_damping: Option<f64>,
}

impl DeviceLimitArgs {
    /// The limits to state: `None` when no flag was given; otherwise the
    /// given ones, each one not given set to `f64::MAX` (no limit of the
    /// device's own there: the server renders within the stricter of each
    /// limit and the scene's profile, so the profile's applies).
    pub fn limits(&self) -> Option<DeviceLimits> {
        let given = [
            self.max_force,
            self.max_force_rate,
            self.max_stiffness,
            self.max_damping,
        ];
        given.iter().any(Option::is_some).then(|| {
            let [max_force, max_force_rate, max_stiffness, max_damping] =
                given.map(|v| v.unwrap_or(f64::MAX));
            DeviceLimits {
                max_force,
                max_force_rate,
                max_stiffness,
                max_damping,
            }
        })
    }

    /// `builder` stating [`DeviceLimitArgs::limits`] (unchanged without any).
    pub fn state_in(&self, builder: ClientBuilder) -> ClientBuilder {
        match self.limits() {
            Some(limits) => builder.device_limits(limits),
            None => builder,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_flag_states_no_limits_and_one_flag_leaves_the_others_to_the_profile() {
        assert_eq!(DeviceLimitArgs::default().limits(), None);
        let one = DeviceLimitArgs {
            max_force: Some(1.0),
            ..DeviceLimitArgs::default()
        };
        let limits = one.limits().unwrap();
        assert_eq!(limits.max_force, 1.0);
        assert_eq!(limits.max_damping, f64::MAX);
        assert!(limits.is_valid());
    }
}
