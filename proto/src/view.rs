//! The view services: what a viewer or logger reads of a running scene
//! (`docs/architecture.md`, "View services").
//!
//! Two publish-subscribe services per instance, written by the server from
//! a thread that is neither the solver nor the haptic thread:
//! - `view_mesh` ([`ViewMeshHeader`] user header, payload `[ViewCell]`):
//!   the connectivity of every surface (walls, then bodies), published at
//!   start and again whenever it changes (a reset, a rebuilt scene), kept
//!   as history for late subscribers;
//! - `view` ([`ViewHeader`] user header, payload `[ViewPoint]`): one frame at
//!   the view rate (default 30 Hz): the fluid particles (every
//!   [`ViewHeader::stride`]-th one), then the vertices of every surface of
//!   the mesh in the mesh's part order, and the probes in the header.
//!
//! A frame belongs to the mesh whose [`ViewMeshHeader::generation`] equals
//! its [`ViewHeader::mesh_generation`]; a reader holding another generation
//! waits for the matching mesh.

use iceoryx2::prelude::ZeroCopySend;

use crate::NameBytes;

/// Largest number of probes described in a [`ViewHeader`].
pub const MAX_VIEW_PROBES: usize = 4;
/// Largest number of surfaces (walls and bodies) in a [`ViewMeshHeader`].
pub const MAX_VIEW_PARTS: usize = 32;

/// One point of a [`ViewHeader`] frame (20 bytes, alignment 4): a fluid
/// particle or a surface vertex.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("sphaptic_v4_ViewPoint")]
pub struct ViewPoint {
    /// Position (m); `z = 0` in a 2D scene.
    pub position: [f32; 3],
    /// Speed `|v|` (m/s).
    pub speed: f32,
    /// Pressure (Pa): the particle's, or the fluid's load on a body vertex
    /// (zero on walls).
    pub pressure: f32,
}

/// One probe in a [`ViewHeader`] (112 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("sphaptic_v4_ViewProbe")]
pub struct ViewProbe {
    /// The probe body in the simulation (m).
    pub position: [f64; 3],
    /// The haptic proxy the body is driven towards (m).
    pub proxy: [f64; 3],
    /// The device position of the newest pose (m).
    pub device: [f64; 3],
    /// The fluid's force on the probe body in the newest step (N).
    pub force: [f64; 3],
    /// Tip radius (m).
    pub radius: f64,
    /// Fluid particles in contact with it.
    pub contacts: u32,
    /// 1 while a client drives it, 0 when parked.
    pub active: u32,
}

/// User header of a `view` frame (fixed size, alignment 8).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("sphaptic_v4_ViewHeader")]
pub struct ViewHeader {
    /// Frame counter, from 0 at server start.
    pub frame: u64,
    /// Server monotonic clock when the frame was taken (ns).
    pub server_time_ns: u64,
    /// The [`ViewMeshHeader::generation`] this frame's vertices belong to.
    pub mesh_generation: u64,
    /// Simulated time (s).
    pub sim_time: f64,
    /// Solver steps per wall second since the previous frame (Hz).
    pub solver_rate_hz: f64,
    /// Simulated seconds per wall second since the previous frame.
    pub real_time_factor: f64,
    /// Poses answered per wall second since the previous frame (Hz).
    pub haptic_rate_hz: f64,
    /// Mean of the answer latency over the poses answered since the
    /// previous frame (µs): from the client's `client_time_ns` to the
    /// server's publication of the force, on the shared monotonic clock;
    /// the round trip less the force's way back. Zero if none.
    pub answer_latency_mean_us: f64,
    /// Largest answer latency since the previous frame (µs).
    pub answer_latency_max_us: f64,
    /// Fluid particles in the simulation.
    pub fluid_total: u32,
    /// Fluid points at the start of the payload.
    pub fluid_points: u32,
    /// The payload holds every `stride`-th fluid particle (1: all).
    pub stride: u32,
    /// Surface vertices after the fluid points (the mesh parts' vertex
    /// counts, summed).
    pub mesh_points: u32,
    /// Valid entries of `probes`.
    pub probe_count: u32,
    /// Dimension of the scene (2 or 3).
    pub dimension: u32,
    /// The probes.
    pub probes: [ViewProbe; MAX_VIEW_PROBES],
}

/// Kinds of [`ViewPart::kind`].
pub mod part_kind {
    /// A wall (boundary particles' surface or compliant polygons).
    pub const WALL: u32 = 0;
    /// A deformable body.
    pub const BODY: u32 = 1;
}

/// One surface of the mesh (56 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("sphaptic_v4_ViewPart")]
pub struct ViewPart {
    /// Wall or body name (NUL-padded UTF-8).
    pub name: NameBytes,
    /// [`part_kind`].
    pub kind: u32,
    /// Its first vertex among a frame's surface vertices.
    pub first_vertex: u32,
    /// Its number of vertices.
    pub vertex_count: u32,
    /// Its first cell in the mesh payload.
    pub first_cell: u32,
    /// Its number of cells.
    pub cell_count: u32,
    /// 1 if its vertices move between frames, 0 if they stay.
    pub moving: u32,
}

/// User header of a `view_mesh` message.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("sphaptic_v4_ViewMeshHeader")]
pub struct ViewMeshHeader {
    /// Changes whenever the connectivity does.
    pub generation: u64,
    /// Valid entries of `parts`.
    pub part_count: u32,
    /// Dimension of the scene (2 or 3).
    pub dimension: u32,
    /// The surfaces, walls first.
    pub parts: [ViewPart; MAX_VIEW_PARTS],
}

/// A cell of a surface: a triangle (3D), or a segment `[a, b, b]` (2D);
/// indices local to the part's vertices.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("sphaptic_v4_ViewCell")]
pub struct ViewCell {
    /// Vertex indices.
    pub vertices: [u32; 3],
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, size_of};

    #[test]
    fn view_layouts_match_the_documented_c_layout() {
        assert_eq!((size_of::<ViewPoint>(), align_of::<ViewPoint>()), (20, 4));
        assert_eq!((size_of::<ViewProbe>(), align_of::<ViewProbe>()), (112, 8));
        assert_eq!(
            size_of::<ViewHeader>(),
            9 * 8 + 6 * 4 + MAX_VIEW_PROBES * 112
        );
        assert_eq!(size_of::<ViewPart>(), 56);
        assert_eq!(
            (size_of::<ViewMeshHeader>(), align_of::<ViewMeshHeader>()),
            (16 + MAX_VIEW_PARTS * 56, 8)
        );
        assert_eq!((size_of::<ViewCell>(), align_of::<ViewCell>()), (12, 4));
    }
}
