//! Solid boundaries: classic boundary particles and the paper's compliant
//! polygons (section 3.2).

pub mod compliant;
pub mod geometry;
pub mod particles;
pub mod walls;
