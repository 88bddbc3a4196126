//! Writers for ParaView (VTK XML `.vtu`/`.vtp` and `.pvd` series) and CSV.
//!
//! Every VTK array is written inline in VTK's "binary" format: base64 of a
//! little-endian `UInt64` byte count followed, as a separate base64 block,
//! by the little-endian array bytes (`header_type="UInt64"`, no
//! compression), which is what VTK's own XML writer produces. Files are
//! written to a temporary name and renamed into place, so a reader (or a
//! crash) never sees half a file.

pub mod base64;
pub mod csv;
pub mod frames;
pub mod pvd;
pub mod vtk;
pub mod write;
