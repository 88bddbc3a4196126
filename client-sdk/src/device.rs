//! [`HapticDevice`]: what the device loop drives. Wrap a vendor SDK
//! (OpenHaptics, Force Dimension, libnifalcon) by implementing these
//! calls; see the crate documentation for an example.

use sphaptic_proto::ProbePose;

/// A force and a torque for the device, in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force (N).
    pub force: [f64; 3],
    /// Torque (N·m).
    pub torque: [f64; 3],
}

impl Wrench {
    /// No force, no torque.
    pub const ZERO: Wrench = Wrench {
        force: [0.0; 3],
        torque: [0.0; 3],
    };
}

/// A haptic device as the device loop sees it.
pub trait HapticDevice {
    /// Reads the device pose at loop time `t` (s since the loop started),
    /// in the device's own frame and units when the loop has a
    /// [`crate::WorkspaceMap`] (in the scene frame, metres, without one).
    /// The client fills in `seq`, `probe_id` and `client_time_ns`.
    fn read_pose(&mut self, t: f64) -> ProbePose;
    /// Commands `force` (N) at loop time `t`, in the device's frame (the
    /// scene's without a [`crate::WorkspaceMap`]). A device that renders
    /// torque implements [`HapticDevice::write_wrench`] as well.
    fn write_force(&mut self, force: [f64; 3], t: f64);
    /// Commands `wrench` (force N, torque N·m, device frame) at loop time
    /// `t`: what the device loop calls every tick, after the watchdog (which
    /// zeroes both when it trips). The default commands the force alone
    /// ([`HapticDevice::write_force`]), for a 3-DOF device that renders no
    /// torque; a 6-DOF device overrides it and sends the torque too.
    fn write_wrench(&mut self, wrench: Wrench, t: f64) {
        self.write_force(wrench.force, t);
    }
}

/// No device: a probe resting at the origin that ignores forces. Useful to
/// measure the transport alone.
impl HapticDevice for () {
    fn read_pose(&mut self, _t: f64) -> ProbePose {
        ProbePose::default()
    }

    fn write_force(&mut self, _force: [f64; 3], _t: f64) {}
}
