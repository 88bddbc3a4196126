//! [`HapticDevice`]: what the device loop drives. Wrap a vendor SDK
//! (OpenHaptics, Force Dimension, libnifalcon) by implementing these two
//! calls; see the crate documentation for an example.

use sphaptic_proto::ProbePose;

/// A haptic device as the device loop sees it.
pub trait HapticDevice {
    /// Reads the device pose at loop time `t` (s since the loop started).
    /// The client fills in `seq`, `probe_id` and `client_time_ns`.
    fn read_pose(&mut self, t: f64) -> ProbePose;
    /// Commands `force` (N, scene frame) at loop time `t`.
    fn write_force(&mut self, force: [f64; 3], t: f64);
}

/// No device: a probe resting at the origin that ignores forces. Useful to
/// measure the transport alone.
impl HapticDevice for () {
    fn read_pose(&mut self, _t: f64) -> ProbePose {
        ProbePose::default()
    }

    fn write_force(&mut self, _force: [f64; 3], _t: f64) {}
}
