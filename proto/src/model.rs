//! The answer model (`docs/protocol.md`, "The answer model"): a
//! [`ContactForce`]'s linearisation of itself in the device's position and
//! velocity, evaluated at a later device state, for the tick whose own
//! answer is late.

use nalgebra::{Matrix3, Vector3};

use crate::{ContactForce, force_flags};

/// The force law an answer carries, checked and made passive:
/// `F(x, v) = F_a − K (x − x_a) − B (v − v_a)` with `K`, `B` projected onto
/// symmetric PSD matrices and `|F| ≤ max_force`. A constant plus a PSD
/// spring is the gradient of a potential and a PSD damper only dissipates,
/// so rendering it creates no energy of its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnswerModel {
    /// `seq` of the answer it came from.
    pub seq: u64,
    force: Vector3<f64>,
    torque: [f64; 3],
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    stiffness: Matrix3<f64>,
    damping: Matrix3<f64>,
    max_force: f64,
    valid_s: f64,
}

impl AnswerModel {
    /// The model of `answer`; `None` if the pose was rejected, the model is
    /// valid for no time, its force limit is not positive, or any of its
    /// numbers is not finite (nothing trustworthy to render).
    pub fn of(answer: &ContactForce) -> Option<Self> {
        let finite = |v: &[f64]| v.iter().all(|c| c.is_finite());
        let usable = answer.flags & force_flags::REJECTED == 0
            && answer.model_valid_s.is_finite()
            && answer.model_valid_s > 0.0
            && answer.max_force.is_finite()
            && answer.max_force > 0.0
            && finite(&answer.force)
            && finite(&answer.torque)
            && finite(&answer.device_position)
            && finite(&answer.device_velocity);
        if !usable {
            return None;
        }
        let stiffness = psd_part(&Matrix3::from_row_slice(&answer.stiffness))?;
        let damping = psd_part(&Matrix3::from_row_slice(&answer.damping))?;
        Some(Self {
            seq: answer.seq,
            force: Vector3::from(answer.force),
            torque: answer.torque,
            position: Vector3::from(answer.device_position),
            velocity: Vector3::from(answer.device_velocity),
            stiffness,
            damping,
            max_force: answer.max_force,
            valid_s: answer.model_valid_s,
        })
    }

    /// The force at device position `x` and velocity `v` (N):
    /// `F_a − K (x − x_a) − B (v − v_a)`, scaled down to `max_force` if
    /// longer; zero if `x`, `v` or the result is not finite.
    pub fn force_at(&self, x: &[f64; 3], v: &[f64; 3]) -> [f64; 3] {
        let (x, v) = (Vector3::from(*x), Vector3::from(*v));
        let mut f =
            self.force - self.stiffness * (x - self.position) - self.damping * (v - self.velocity);
        let magnitude = f.norm();
        if !magnitude.is_finite() {
            return [0.0; 3];
        }
        if magnitude > self.max_force {
            f *= self.max_force / magnitude;
        }
        f.into()
    }

    /// The answer's torque (N·m), rendered unchanged.
    pub fn torque(&self) -> [f64; 3] {
        self.torque
    }

    /// The device velocity the answer was computed at (m/s): what
    /// [`AnswerModel::force_at`] takes when the device measures none.
    pub fn velocity(&self) -> [f64; 3] {
        self.velocity.into()
    }

    /// The largest force magnitude it renders (N): the answer's
    /// `max_force`.
    pub fn max_force(&self) -> f64 {
        self.max_force
    }

    /// How long after its arrival the server lets it be rendered (s).
    pub fn valid_s(&self) -> f64 {
        self.valid_s
    }

    /// The stiffness after the PSD projection (N/m).
    pub fn stiffness(&self) -> Matrix3<f64> {
        self.stiffness
    }

    /// The damping after the PSD projection (N·s/m).
    pub fn damping(&self) -> Matrix3<f64> {
        self.damping
    }
}

/// Nearest symmetric positive semidefinite matrix to `m` (Frobenius norm):
/// the symmetric part with its negative eigenvalues set to zero. `None` if
/// the symmetric part is not finite or its eigendecomposition does not
/// converge.
pub fn psd_part(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    const MAX_ITERATIONS: usize = 256;
    let symmetric = m * 0.5 + m.transpose() * 0.5;
    if !symmetric.iter().all(|v| v.is_finite()) {
        return None;
    }
    let eigen = symmetric.try_symmetric_eigen(f64::EPSILON, MAX_ITERATIONS)?;
    let clamped = eigen.eigenvalues.map(|l| l.max(0.0));
    let psd =
        eigen.eigenvectors * Matrix3::from_diagonal(&clamped) * eigen.eigenvectors.transpose();
    let psd = psd * 0.5 + psd.transpose() * 0.5;
    psd.iter().all(|v| v.is_finite()).then_some(psd)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wall below z = 0 felt through k_c = 500 in series with K = 1500
    /// (375 N/m along z), answered 2 mm deep at rest.
    fn answer() -> ContactForce {
        let mut stiffness = [0.0; 9];
        stiffness[8] = 375.0;
        let mut damping = [0.0; 9];
        damping[8] = 2.0;
        ContactForce {
            seq: 7,
            force: [0.0, 0.0, 0.75],
            device_position: [0.01, 0.0, -0.002],
            device_velocity: [0.0, 0.0, -0.01],
            stiffness,
            damping,
            max_force: 3.0,
            model_valid_s: 0.1,
            ..ContactForce::default()
        }
    }

    #[test]
    fn a_known_linearisation_gives_the_analytic_force() {
        let model = AnswerModel::of(&answer()).unwrap();
        // 1 mm deeper, 5 cm/s faster inward: 0.75 + 375·0.001 + 2·0.04.
        let f = model.force_at(&[0.02, 0.0, -0.003], &[0.0, 0.0, -0.05]);
        assert!((f[2] - (0.75 + 0.375 + 0.08)).abs() < 1e-12, "{f:?}");
        assert_eq!((f[0], f[1]), (0.0, 0.0), "no stiffness sideways");
        // At the answered state it is the answer.
        assert_eq!(
            model.force_at(&[0.01, 0.0, -0.002], &[0.0, 0.0, -0.01]),
            [0.0, 0.0, 0.75]
        );
        assert_eq!(model.seq, 7);
    }

    #[test]
    fn stiffness_and_damping_are_projected_onto_symmetric_psd() {
        let mut a = answer();
        // Symmetric part diag(−100, 200, 375) plus a skew part: the PSD part
        // is diag(0, 200, 375).
        a.stiffness = [-100.0, 30.0, 0.0, -30.0, 200.0, 0.0, 0.0, 0.0, 375.0];
        a.damping = [-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0];
        let model = AnswerModel::of(&a).unwrap();
        let expected = Matrix3::from_diagonal(&Vector3::new(0.0, 200.0, 375.0));
        assert!(
            (model.stiffness() - expected).norm() < 1e-9,
            "{}",
            model.stiffness()
        );
        assert_eq!(model.damping(), Matrix3::zeros());
        // Pushed along −x (where the raw matrix would pull further in) the
        // force stays that of the answer.
        let f = model.force_at(&[0.0, 0.0, -0.002], &[0.0, 0.0, -0.01]);
        assert!(
            (Vector3::from(f) - Vector3::new(0.0, 0.0, 0.75)).norm() < 1e-9,
            "{f:?}"
        );
    }

    #[test]
    fn the_rendered_force_is_clamped_to_max_force() {
        let model = AnswerModel::of(&answer()).unwrap();
        // 10 cm deeper: 0.75 + 37.5 N asked, 3 N rendered along +z.
        let f = model.force_at(&[0.01, 0.0, -0.102], &[0.0, 0.0, -0.01]);
        assert!(
            (f[2] - 3.0).abs() < 1e-12 && f[0] == 0.0 && f[1] == 0.0,
            "{f:?}"
        );
    }

    #[test]
    fn non_finite_input_or_model_renders_zero_or_nothing() {
        let model = AnswerModel::of(&answer()).unwrap();
        assert_eq!(model.force_at(&[f64::NAN, 0.0, 0.0], &[0.0; 3]), [0.0; 3]);
        assert_eq!(
            model.force_at(&[0.0; 3], &[f64::INFINITY, 0.0, 0.0]),
            [0.0; 3]
        );
        assert_eq!(
            model.force_at(&[1e308, 0.0, -1e308], &[0.0; 3]),
            [0.0; 3],
            "overflow"
        );
        for poison in [
            |a: &mut ContactForce| a.stiffness[4] = f64::NAN,
            |a: &mut ContactForce| a.damping[0] = f64::INFINITY,
            |a: &mut ContactForce| a.force[1] = f64::NAN,
            |a: &mut ContactForce| a.device_position[0] = f64::NEG_INFINITY,
            |a: &mut ContactForce| a.max_force = f64::NAN,
            |a: &mut ContactForce| a.max_force = 0.0,
            |a: &mut ContactForce| a.model_valid_s = 0.0,
            |a: &mut ContactForce| a.flags = force_flags::REJECTED,
        ] {
            let mut a = answer();
            poison(&mut a);
            assert_eq!(AnswerModel::of(&a), None, "{a:?}");
        }
    }
}
