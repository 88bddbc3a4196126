//! Deformable bodies: 2-simplex meshes with a mass-spring-dashpot on every
//! edge (paper section 3.1).

pub mod simplex;
