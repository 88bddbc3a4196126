//! Validation of incoming poses: a pose the haptic thread cannot trust is
//! rejected before it reaches a proxy.

use nalgebra::Vector3;
use sphaptic_proto::{DeviceLimits, ProbePose};

/// Where poses may be: a ball in the scene frame, and a speed limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    /// Centre of the accepted ball (m). Default origin.
    pub center: Vector3<f64>,
    /// Radius of the accepted ball (m). Default 2 m.
    pub radius: f64,
    /// Largest accepted device speed (m/s). Default 50 m/s.
    pub max_speed: f64,
}

impl Default for Workspace {
    fn default() -> Self {
        Self {
            center: Vector3::zeros(),
            radius: 2.0,
            max_speed: 50.0,
        }
    }
}

/// Why a pose was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// A position, orientation or velocity component is NaN or infinite.
    NotFinite,
    /// The position lies outside the workspace ball.
    OutsideWorkspace,
    /// The velocity exceeds the workspace speed limit.
    TooFast,
    /// The probe id is not one of the scene's probes.
    UnknownProbe,
    /// The pose states device limits ([`DeviceLimits`]) that are not all
    /// finite and positive.
    BadLimits,
}

impl Workspace {
    /// Accepts `pose` or says why not; `max_probes` is the scene's probe count.
    pub fn check(&self, pose: &ProbePose, max_probes: usize) -> Result<(), Rejection> {
        let finite = pose
            .position
            .iter()
            .chain(&pose.orientation)
            .chain(&pose.linear_velocity)
            .chain(&pose.angular_velocity)
            .all(|v| v.is_finite());
        if !finite {
            return Err(Rejection::NotFinite);
        }
        if pose.probe_id as usize >= max_probes {
            return Err(Rejection::UnknownProbe);
        }
        if (Vector3::from(pose.position) - self.center).norm() > self.radius {
            return Err(Rejection::OutsideWorkspace);
        }
        if Vector3::from(pose.linear_velocity).norm() > self.max_speed {
            return Err(Rejection::TooFast);
        }
        if DeviceLimits::of(pose).is_some_and(|l| !l.is_valid()) {
            return Err(Rejection::BadLimits);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_distant_fast_and_unknown_poses_are_rejected() {
        let ws = Workspace::default();
        let ok = ProbePose::default();
        assert_eq!(ws.check(&ok, 1), Ok(()));
        let with = |f: &dyn Fn(&mut ProbePose)| {
            let mut p = ok;
            f(&mut p);
            ws.check(&p, 1)
        };
        assert_eq!(
            with(&|p| p.position[1] = f64::NAN),
            Err(Rejection::NotFinite)
        );
        assert_eq!(
            with(&|p| p.orientation[0] = f64::INFINITY),
            Err(Rejection::NotFinite)
        );
        assert_eq!(
            with(&|p| p.position[2] = 1e9),
            Err(Rejection::OutsideWorkspace)
        );
        assert_eq!(
            with(&|p| p.linear_velocity[0] = 1e3),
            Err(Rejection::TooFast)
        );
        assert_eq!(with(&|p| p.probe_id = 1), Err(Rejection::UnknownProbe));
        let limits = DeviceLimits {
            max_force: 2.0,
            max_force_rate: 400.0,
            max_stiffness: 800.0,
            max_damping: 4.0,
        };
        assert_eq!(with(&|p| limits.state_in(p)), Ok(()));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let l = DeviceLimits {
                max_damping: bad,
                ..limits
            };
            assert_eq!(with(&|p| l.state_in(p)), Err(Rejection::BadLimits), "{bad}");
        }
        // Without HAS_LIMITS the fields are ignored.
        assert_eq!(with(&|p| p.max_force = f64::NAN), Ok(()));
    }
}
