//! The world-step stages that only a 3D world has. Deformable bodies are
//! simplex meshes in space (section 3.1): a world of dimension `D` runs the
//! stages of [`Dim<D>`], which are the body stages for `Dim<3>` and nothing
//! for `Dim<2>`. The choice is made by the compiler when a world is built
//! ([`crate::sim::world::World::new`]), so changing a type a 3D stage needs
//! breaks the build instead of silently skipping the stage.

use super::coupling::{CouplingScratch, DeformableBody, couple_fluid};
use super::wall_contact::BodyWall;
use crate::sim::probe::Probe;
use crate::sim::{Real, Vec3, VecD};

/// The dimension `D` as a type, to hang its stages on.
#[derive(Clone, Copy, Debug, Default)]
pub struct Dim<const D: usize>;

/// Stages of a world step that exist in some dimensions only (see the
/// module documentation), each acting on the world's bodies.
pub trait BodyStages<const D: usize>: Sync {
    /// Advances every body from simulated time `time` by `dt` (s) under its
    /// held loads and the uniform `acceleration` (m/s², gravity plus body
    /// force) ([`DeformableBody::advance`]).
    fn advance(
        &self,
        bodies: &mut [DeformableBody],
        time: f64,
        dt: f64,
        acceleration: Option<VecD<D>>,
    );

    /// Fluid–body coupling (section 3.3, [`couple_fluid`]): every body's
    /// surface on fluid particles of mass `mass` (kg) at `positions` moving
    /// at `velocities`, seen through their image nearest each body along the
    /// axes where `period` (m) is positive; adds the contact accelerations
    /// and loads the bodies with the reactions. `dt` (s) caps friction.
    #[allow(clippy::too_many_arguments)]
    fn couple_fluid(
        &self,
        bodies: &mut [DeformableBody],
        positions: &[VecD<D>],
        velocities: &[VecD<D>],
        mass: Real,
        period: Vec3,
        dt: Real,
        accelerations: &mut [VecD<D>],
        scratch: &mut CouplingScratch,
    );

    /// Every body vertex against `walls` ([`DeformableBody::meet_walls`]),
    /// each body seen at its periodic home in the domain `home` (its lower
    /// corner and periods, m, [`crate::sim::world::World::periodic_box`]); the reactions add to `wall_forces` (N). `dt` (s) is the
    /// step the forces act over.
    fn meet_walls(
        &self,
        bodies: &mut [DeformableBody],
        walls: &[BodyWall<'_, D>],
        home: (Vec3, Vec3),
        dt: Real,
        wall_forces: &mut [VecD<D>],
    );

    /// Every probe presses every body's vertices ([`DeformableBody::press`]);
    /// the probes take the reactions. `dt` (s) caps friction.
    fn press_probes(&self, bodies: &mut [DeformableBody], probes: &mut [Probe<D>], dt: Real);

    /// The first fluid particle inside a body deeper than its contact
    /// reaches ([`DeformableBody::first_inside`]): the body's index, the
    /// particle's, its depth and the tolerance (m). Particles meet each
    /// body through their image nearest to it along the axes where
    /// `period` (m) is positive.
    fn first_inside(
        &self,
        bodies: &[DeformableBody],
        positions: &[VecD<D>],
        period: Vec3,
    ) -> Option<(usize, usize, Real, Real)>;
}

/// A 2D world has no bodies: no body stage runs.
impl BodyStages<2> for Dim<2> {
    fn advance(&self, _: &mut [DeformableBody], _: f64, _: f64, _: Option<VecD<2>>) {}

    fn couple_fluid(
        &self,
        _: &mut [DeformableBody],
        _: &[VecD<2>],
        _: &[VecD<2>],
        _: Real,
        _: Vec3,
        _: Real,
        _: &mut [VecD<2>],
        _: &mut CouplingScratch,
    ) {
    }

    fn meet_walls(
        &self,
        _: &mut [DeformableBody],
        _: &[BodyWall<'_, 2>],
        _: (Vec3, Vec3),
        _: Real,
        _: &mut [VecD<2>],
    ) {
    }

    fn press_probes(&self, _: &mut [DeformableBody], _: &mut [Probe<2>], _: Real) {}

    fn first_inside(
        &self,
        _: &[DeformableBody],
        _: &[VecD<2>],
        _: Vec3,
    ) -> Option<(usize, usize, Real, Real)> {
        None
    }
}

/// The body stages of a 3D world.
impl BodyStages<3> for Dim<3> {
    fn advance(
        &self,
        bodies: &mut [DeformableBody],
        time: f64,
        dt: f64,
        acceleration: Option<Vec3>,
    ) {
        let g = acceleration.unwrap_or_else(Vec3::zeros);
        for b in bodies {
            b.advance(time, dt, g);
        }
    }

    fn couple_fluid(
        &self,
        bodies: &mut [DeformableBody],
        positions: &[Vec3],
        velocities: &[Vec3],
        mass: Real,
        period: Vec3,
        dt: Real,
        accelerations: &mut [Vec3],
        scratch: &mut CouplingScratch,
    ) {
        couple_fluid(
            bodies,
            positions,
            velocities,
            mass,
            period,
            dt,
            accelerations,
            scratch,
        );
    }

    fn meet_walls(
        &self,
        bodies: &mut [DeformableBody],
        walls: &[BodyWall<'_, 3>],
        (origin, period): (Vec3, Vec3),
        dt: Real,
        wall_forces: &mut [Vec3],
    ) {
        for b in bodies {
            let shift = b.home_shift(origin, period);
            b.meet_walls(walls, shift, dt, wall_forces);
        }
    }

    fn press_probes(&self, bodies: &mut [DeformableBody], probes: &mut [Probe<3>], dt: Real) {
        for body in bodies {
            for probe in probes.iter_mut() {
                body.press(probe, dt);
            }
        }
    }

    fn first_inside(
        &self,
        bodies: &[DeformableBody],
        positions: &[Vec3],
        period: Vec3,
    ) -> Option<(usize, usize, Real, Real)> {
        bodies.iter().enumerate().find_map(|(k, b)| {
            b.first_inside(positions, period)
                .map(|(i, depth, tolerance)| (k, i, depth, tolerance))
        })
    }
}
