//! Writers for ParaView (VTK XML `.vtu`/`.vtp` and `.pvd` series) and CSV.

pub mod vtk;
