//! [`WorkspaceMap`]: from a device's axes and units to the scene's, and
//! back for the forces.
//!
//! A device SDK reports its handle in its own frame and units (OpenHaptics:
//! y up, x right, z towards the user, millimetres); the scenes are z up in
//! metres. The map is `x_scene = R (s x_device) + o`: a rotation `R`, a
//! scale `s` (scene metres per device unit) and an offset `o` (m). Forces
//! and torques are physical quantities in newtons and N·m on both sides, so
//! they come back by the inverse rotation `Rᵀ` alone, never scaled by `s`.

/// A rotation, scale and offset from device coordinates to scene
/// coordinates (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkspaceMap {
    /// `R`, row-major: scene = `rotation · device`.
    rotation: [[f64; 3]; 3],
    /// `R` as the unit quaternion `[w, x, y, z]`, for orientations.
    quaternion: [f64; 4],
    scale: f64,
    offset: [f64; 3],
}

/// Why [`WorkspaceMap::new`] refused its arguments.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum WorkspaceMapError {
    /// The matrix is not a rotation (`RᵀR = I` and `det R = +1` within
    /// 1e-9, finite).
    #[error("the matrix is not a proper rotation (orthonormal, determinant +1)")]
    NotARotation,
    /// The scale is not finite and positive.
    #[error("the scale must be finite and positive, got {0}")]
    BadScale(f64),
    /// The offset is not finite.
    #[error("the offset must be finite")]
    BadOffset,
}

fn mul(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

fn mul_transposed(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| m[0][i] * v[0] + m[1][i] * v[1] + m[2][i] * v[2])
}

/// The Hamilton product `a ⊗ b` of quaternions `[w, x, y, z]`.
fn quaternion_product(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// The unit quaternion of rotation matrix `m` (Shepperd's method: from the
/// largest of `1 + trace` and the three `1 + 2 m_ii − trace`, so the square
/// root is never of a small number).
fn quaternion_of(m: &[[f64; 3]; 3]) -> [f64; 4] {
    let trace = m[0][0] + m[1][1] + m[2][2];
    let candidates = [
        1.0 + trace,
        1.0 + 2.0 * m[0][0] - trace,
        1.0 + 2.0 * m[1][1] - trace,
        1.0 + 2.0 * m[2][2] - trace,
    ];
    let (largest, value) =
        candidates
            .iter()
            .copied()
            .enumerate()
            .fold(
                (0, f64::MIN),
                |best, (i, v)| if v > best.1 { (i, v) } else { best },
            );
    let r = value.sqrt();
    let k = 0.5 / r;
    match largest {
        0 => [
            0.5 * r,
            (m[2][1] - m[1][2]) * k,
            (m[0][2] - m[2][0]) * k,
            (m[1][0] - m[0][1]) * k,
        ],
        1 => [
            (m[2][1] - m[1][2]) * k,
            0.5 * r,
            (m[0][1] + m[1][0]) * k,
            (m[0][2] + m[2][0]) * k,
        ],
        2 => [
            (m[0][2] - m[2][0]) * k,
            (m[0][1] + m[1][0]) * k,
            0.5 * r,
            (m[1][2] + m[2][1]) * k,
        ],
        _ => [
            (m[1][0] - m[0][1]) * k,
            (m[0][2] + m[2][0]) * k,
            (m[1][2] + m[2][1]) * k,
            0.5 * r,
        ],
    }
}

impl WorkspaceMap {
    /// The map `x_scene = rotation · (scale · x_device) + offset`;
    /// `rotation` is row-major and must be a proper rotation, `scale`
    /// (scene metres per device unit) finite and positive, `offset` (m)
    /// finite.
    pub fn new(
        rotation: [[f64; 3]; 3],
        scale: f64,
        offset: [f64; 3],
    ) -> Result<Self, WorkspaceMapError> {
        let r = &rotation;
        let orthonormal = (0..3).all(|i| {
            (0..3).all(|j| {
                let dot: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
                let expected = if i == j { 1.0 } else { 0.0 };
                (dot - expected).abs() < 1e-9
            })
        });
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        if !orthonormal || (det - 1.0).abs() >= 1e-9 {
            return Err(WorkspaceMapError::NotARotation);
        }
        if !(scale.is_finite() && scale > 0.0) {
            return Err(WorkspaceMapError::BadScale(scale));
        }
        if !offset.iter().all(|v| v.is_finite()) {
            return Err(WorkspaceMapError::BadOffset);
        }
        Ok(Self {
            rotation,
            quaternion: quaternion_of(&rotation),
            scale,
            offset,
        })
    }

    /// Device coordinates are scene coordinates.
    pub fn identity() -> Self {
        Self {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            quaternion: [1.0, 0.0, 0.0, 0.0],
            scale: 1.0,
            offset: [0.0; 3],
        }
    }

    /// OpenHaptics' frame (x right, y up, z towards the user, millimetres)
    /// to the scenes' z-up metres: device x → scene x, device y (up) →
    /// scene z, device z (towards the user) → scene −y, scaled by 1e-3; the
    /// rotation by +90° about x.
    pub fn y_up_millimetres() -> Self {
        Self {
            rotation: [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
            quaternion: [
                std::f64::consts::FRAC_1_SQRT_2,
                std::f64::consts::FRAC_1_SQRT_2,
                0.0,
                0.0,
            ],
            scale: 1e-3,
            offset: [0.0; 3],
        }
    }

    /// This map with `offset` (m, scene frame) in place of its own (e.g.
    /// to put the device's centre at a scene's probe rest position).
    pub fn with_offset(self, offset: [f64; 3]) -> Result<Self, WorkspaceMapError> {
        Self::new(self.rotation, self.scale, offset)
    }

    /// The rotation `R`, row-major (device → scene).
    pub fn rotation(&self) -> [[f64; 3]; 3] {
        self.rotation
    }

    /// The scale `s` (scene metres per device unit).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The offset `o` (m).
    pub fn offset(&self) -> [f64; 3] {
        self.offset
    }

    /// A device position (device units) in the scene (m):
    /// `R (s x) + o`.
    pub fn position_to_scene(&self, device: &[f64; 3]) -> [f64; 3] {
        let rotated = mul(&self.rotation, &device.map(|c| c * self.scale));
        std::array::from_fn(|i| rotated[i] + self.offset[i])
    }

    /// A scene position (m) in device units: `Rᵀ (x − o) / s`, the inverse
    /// of [`WorkspaceMap::position_to_scene`].
    pub fn position_to_device(&self, scene: &[f64; 3]) -> [f64; 3] {
        let shifted: [f64; 3] = std::array::from_fn(|i| scene[i] - self.offset[i]);
        mul_transposed(&self.rotation, &shifted).map(|c| c / self.scale)
    }

    /// A device pose in the scene: position by
    /// [`WorkspaceMap::position_to_scene`], linear velocity by `R s`,
    /// angular velocity by `R`, orientation `q_R ⊗ q`. Everything else
    /// (flags, buttons, stated limits) is kept.
    pub fn pose_to_scene(&self, pose: &sphaptic_proto::ProbePose) -> sphaptic_proto::ProbePose {
        sphaptic_proto::ProbePose {
            position: self.position_to_scene(&pose.position),
            orientation: quaternion_product(&self.quaternion, &pose.orientation),
            linear_velocity: mul(
                &self.rotation,
                &pose.linear_velocity.map(|c| c * self.scale),
            ),
            angular_velocity: mul(&self.rotation, &pose.angular_velocity),
            ..*pose
        }
    }

    /// A force or torque in the scene frame (N, N·m) in the device's frame:
    /// rotated by `Rᵀ`, not scaled (newtons are newtons on both sides).
    pub fn vector_to_device(&self, scene: &[f64; 3]) -> [f64; 3] {
        mul_transposed(&self.rotation, scene)
    }
}

impl Default for WorkspaceMap {
    fn default() -> Self {
        Self::identity()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sphaptic_proto::ProbePose;

    fn close(a: &[f64], b: &[f64], tolerance: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tolerance)
    }

    #[test]
    fn y_up_millimetres_maps_openhaptics_axes_to_z_up_metres() {
        let map = WorkspaceMap::y_up_millimetres();
        // 10 mm up on the device is 1 cm up (+z) in the scene; 20 mm towards
        // the user is 2 cm towards −y; x stays x.
        assert_eq!(map.position_to_scene(&[0.0, 10.0, 0.0]), [0.0, 0.0, 0.01]);
        assert_eq!(map.position_to_scene(&[0.0, 0.0, 20.0]), [0.0, -0.02, 0.0]);
        assert_eq!(map.position_to_scene(&[5.0, 0.0, 0.0]), [0.005, 0.0, 0.0]);
        // The preset's quaternion is the rotation's own.
        let q = quaternion_of(&map.rotation);
        assert!(close(&q, &map.quaternion, 1e-15), "{q:?}");
    }

    #[test]
    fn positions_round_trip_and_forces_rotate_without_the_unit_scale() {
        let tilted = WorkspaceMap::new(
            // 30° about z.
            [
                [0.75f64.sqrt(), -0.5, 0.0],
                [0.5, 0.75f64.sqrt(), 0.0],
                [0.0, 0.0, 1.0],
            ],
            1e-3,
            [0.1, -0.2, 0.05],
        )
        .unwrap();
        for map in [WorkspaceMap::y_up_millimetres(), tilted] {
            for device in [[12.5, -40.0, 73.25], [0.0, 0.0, 0.0], [-150.0, 88.0, -1.0]] {
                let back = map.position_to_device(&map.position_to_scene(&device));
                assert!(close(&back, &device, 1e-12), "{device:?} → {back:?}");
            }
            // A force of 2 N straight up in the scene is 2 N along the
            // device's up axis: rotated, and its norm kept (not × 1e3).
            let f = map.vector_to_device(&[0.0, 0.0, 2.0]);
            let norm = f.iter().map(|c| c * c).sum::<f64>().sqrt();
            assert!((norm - 2.0).abs() < 1e-12, "{f:?}");
            // Force and position rotate alike: the force points along the
            // device direction of the scene's +z (one scene metre up, in
            // device units, times the scale).
            let o = map.offset;
            let origin = map.position_to_device(&o);
            let one_up = map.position_to_device(&[o[0], o[1], o[2] + 1.0]);
            let z_in_device: [f64; 3] =
                std::array::from_fn(|i| (one_up[i] - origin[i]) * map.scale);
            assert!(close(&f.map(|c| c / 2.0), &z_in_device, 1e-12), "{f:?}");
        }
        let f = WorkspaceMap::y_up_millimetres().vector_to_device(&[0.0, 0.0, 2.0]);
        assert!(close(&f, &[0.0, 2.0, 0.0], 1e-15), "{f:?}");
    }

    #[test]
    fn poses_map_velocity_by_scale_and_orientation_by_the_rotation() {
        let map = WorkspaceMap::y_up_millimetres();
        let pose = ProbePose {
            position: [0.0, 10.0, 0.0],
            linear_velocity: [0.0, 100.0, 0.0], // 100 mm/s up
            angular_velocity: [0.0, 1.0, 0.0],
            buttons: 3,
            ..ProbePose::default()
        };
        let scene = map.pose_to_scene(&pose);
        assert!(close(&scene.linear_velocity, &[0.0, 0.0, 0.1], 1e-15));
        assert!(close(&scene.angular_velocity, &[0.0, 0.0, 1.0], 1e-15));
        // The device at its identity orientation is the map's rotation.
        assert!(close(&scene.orientation, &map.quaternion, 1e-15));
        assert_eq!(scene.buttons, 3);
        assert_eq!(WorkspaceMap::identity().pose_to_scene(&pose), pose);
    }

    #[test]
    fn a_matrix_that_is_not_a_rotation_is_refused() {
        let mirror = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
        assert_eq!(
            WorkspaceMap::new(mirror, 1.0, [0.0; 3]),
            Err(WorkspaceMapError::NotARotation)
        );
        let sheared = [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(WorkspaceMap::new(sheared, 1.0, [0.0; 3]).is_err());
        let identity = WorkspaceMap::identity().rotation;
        assert_eq!(
            WorkspaceMap::new(identity, 0.0, [0.0; 3]),
            Err(WorkspaceMapError::BadScale(0.0))
        );
        assert_eq!(
            WorkspaceMap::new(identity, 1.0, [f64::NAN, 0.0, 0.0]),
            Err(WorkspaceMapError::BadOffset)
        );
        assert_eq!(
            WorkspaceMap::new(identity, 1.0, [0.0; 3]),
            Ok(WorkspaceMap::identity())
        );
    }
}
