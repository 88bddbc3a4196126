//! Deformable bodies: 2-simplex meshes with a mass-spring-dashpot on every
//! edge (paper section 3.1), loaded by the fluid through their triangles
//! (section 3.3).

pub mod icosphere;
pub mod measure;
pub mod simplex;
