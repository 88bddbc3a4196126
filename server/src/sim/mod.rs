//! Physics only: no threads, no IPC. Equation numbers refer to de la Fraga,
//! Olguín-Díaz and García-Arreguín, "Efficient simulation of the
//! fluid-structure interface", ICINCO 2009.

pub mod body;
pub mod boundary;
pub mod dfsph;
pub mod eos;
pub mod fluid;
pub mod grid;
pub mod guard;
pub mod kernel;
pub mod mesh_io;
pub mod probe;
pub mod snapshot;
pub mod timers;
pub mod world;

/// Scalar type of particle state (struct of arrays). Time and accumulated
/// energies are `f64`.
pub type Real = f32;
/// A point or vector in `D` dimensions.
pub type VecD<const D: usize> = nalgebra::SVector<Real, D>;
/// A point or vector in 3D.
pub type Vec3 = VecD<3>;
