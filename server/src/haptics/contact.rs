//! The local contact model the solver hands to the haptic thread after each
//! step (`docs/architecture.md`, "The job").

use nalgebra::{Matrix3, Vector3};

/// Local linearisation of the environment force on the probe around the
/// state the solver last simulated:
/// `F_env(x, v, a) = f0 − K (x − x0) − B (v − v0) − M a`.
///
/// `k`, `b` and `m` are symmetric positive semidefinite, so a proxy stepped
/// with backward Euler against this model is stable for any of them. `m`
/// is the fluid's added mass: the fluid a probe must push aside to
/// accelerate answers with a force that the solver reports a step late, and
/// a proxy lighter than that added mass, driven by the late force alone,
/// oscillates with growing amplitude (the added-mass instability of
/// partitioned fluid-structure coupling); carried in the proxy's own
/// implicit step it cannot. The fluid's late answer to the probe's
/// acceleration stays in `f0` as well (the kinematic probe's acceleration
/// is too rough a signal to take it out), so through a quick change of
/// speed the device feels up to twice the added mass: an error on the
/// side of stability.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactModel {
    /// Probe position the model was built at (m).
    pub x0: Vector3<f64>,
    /// Probe velocity the model was built at (m/s).
    pub v0: Vector3<f64>,
    /// Environment force on the probe at (x0, v0) (N).
    pub f0: Vector3<f64>,
    /// Stiffness: −∂F/∂x (N/m), symmetric PSD.
    pub k: Matrix3<f64>,
    /// Damping: −∂F/∂v (N·s/m), symmetric PSD.
    pub b: Matrix3<f64>,
    /// Added mass: −∂F/∂a (kg), symmetric PSD.
    pub m: Matrix3<f64>,
    /// Simulated time of the step that built it (s).
    pub sim_time: f64,
    /// Index of the solver step that built it.
    pub step: u64,
    /// Whether any particle or surface touched the probe in that step.
    pub in_contact: bool,
}

impl Default for ContactModel {
    /// No environment: zero force, zero stiffness and damping.
    fn default() -> Self {
        Self {
            x0: Vector3::zeros(),
            v0: Vector3::zeros(),
            f0: Vector3::zeros(),
            k: Matrix3::zeros(),
            b: Matrix3::zeros(),
            m: Matrix3::zeros(),
            sim_time: 0.0,
            step: 0,
            in_contact: false,
        }
    }
}

impl ContactModel {
    /// Evaluates the linear model at zero acceleration,
    /// `f0 − K (x − x0) − B (v − v0)` (N); the `− M a` of an acceleration
    /// `a` is the caller's (the proxy adds `M` to its mass).
    pub fn force_at(&self, x: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        self.f0 - self.k * (x - self.x0) - self.b * (v - self.v0)
    }
}
