//! Deformable bodies: 2-simplex meshes with a mass-spring-dashpot on every
//! edge (paper section 3.1), loaded by the fluid through their triangles
//! (section 3.3).
//!
//! - [`simplex`]: topology (dual of a triangulation, face triangulation);
//!   [`icosphere`] builds the primal sphere.
//! - [`springs`]: the spring-dashpot network and its explicit stability bound;
//!   [`bending`]: each vertex's height above its neighbours' plane.
//! - [`gas`]: the enclosed gas that keeps a body inflated; [`pretension`]
//!   balances its overpressure with spring tensions.
//! - [`mechanics`]: [`SimplexBody`], stepped by sub-stepped semi-implicit Euler;
//!   [`params`]: its scene parameters. [`measure`]: areas, volume, aspect ratio.
//! - [`coupling`]: [`DeformableBody`], a body in the world, two-way coupled
//!   with the fluid and pressed by probes (section 3.3).
//! - [`wall_contact`]: body vertices pushed out of the walls by the walls'
//!   contact law (eqs. 10-22).
//! - [`stages`]: the world-step stages of bodies, which only a 3D world runs.

pub mod bending;
pub mod coupling;
pub mod gas;
pub mod icosphere;
pub mod measure;
pub mod mechanics;
pub mod params;
pub mod pretension;
pub mod simplex;
pub mod springs;
pub mod stages;
pub mod wall_contact;

pub use coupling::{CouplingScratch, DeformableBody, contact_dt_limit, couple_fluid};
pub use mechanics::{SimplexBody, TriangleForceError};
pub use params::{BodyError, SimplexBodyParams};
pub use simplex::{DualError, SimplexMesh, SphereError};
pub use springs::SpringNetwork;
pub use stages::{BodyStages, Dim};
pub use wall_contact::BodyWall;
