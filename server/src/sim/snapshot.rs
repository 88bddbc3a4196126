//! What a recording or a viewer sees of a [`World`] at one instant: the
//! fluid, every wall and body surface, the probes and the wall forces, in
//! plain arrays (`f32`, 3 components, `z = 0` in 2D) that the frame writers
//! and the view publisher convert to their formats.
//!
//! The [`SnapshotLayout`] (surface names, kinds and connectivity) changes
//! only when the world is rebuilt; a [`Snapshot`] holds the values of one
//! instant, its surfaces parallel to the layout's.

use super::VecD;
use super::boundary::geometry::Surface;
use super::world::World;

/// Pads a `D`-vector to 3 components.
fn xyz<const D: usize>(v: &VecD<D>) -> [f32; 3] {
    let mut out = [0.0; 3];
    for (o, c) in out.iter_mut().zip(v.iter()) {
        *o = *c;
    }
    out
}

/// What a surface of the layout is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SurfaceKind {
    /// A wall (either model), named after the scene's `[[walls]]` entry.
    Wall,
    /// A deformable body.
    Body,
}

/// One surface: a whole wall (all its faces) or a body.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceLayout {
    /// Wall or body name from the scene.
    pub name: String,
    /// Wall or body.
    pub kind: SurfaceKind,
    /// Cells as vertex indices into the surface's vertices: triangles in
    /// 3D, segments (two indices) in 2D.
    pub cells: Vec<Vec<u32>>,
    /// Number of vertices (a snapshot's surface holds this many).
    pub vertices: usize,
    /// Whether its vertices move (a body, a moving wall).
    pub moving: bool,
}

/// The surfaces of a world, walls first in scene order, then bodies.
#[derive(Clone, Debug, PartialEq)]
pub struct SnapshotLayout {
    /// Dimension of the world (2 or 3).
    pub dimension: usize,
    /// The surfaces.
    pub surfaces: Vec<SurfaceLayout>,
}

/// The fluid particles' state.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FluidSnapshot {
    /// Positions (m).
    pub positions: Vec<[f32; 3]>,
    /// Velocities (m/s).
    pub velocities: Vec<[f32; 3]>,
    /// Densities (kg/m³).
    pub densities: Vec<f32>,
    /// Pressures (Pa).
    pub pressures: Vec<f32>,
}

/// One surface's vertices at the instant, parallel to its layout.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceSnapshot {
    /// Vertex positions (m).
    pub positions: Vec<[f32; 3]>,
    /// Vertex velocities (m/s); zero on walls.
    pub velocities: Vec<[f32; 3]>,
    /// The fluid's pressure on each vertex (Pa); zero on walls.
    pub pressures: Vec<f32>,
}

/// One probe at the instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ProbeSnapshot {
    /// Position of the probe body (m).
    pub position: [f32; 3],
    /// Where it is driven: the haptic proxy (m).
    pub target: [f32; 3],
    /// The device position of the newest pose (m). The world does not know
    /// the device: [`World::snapshot`] puts the target here and the server
    /// fills in the pose.
    pub device: [f32; 3],
    /// Tip radius (m).
    pub radius: f32,
    /// Fluid's force on the probe (N).
    pub force: [f32; 3],
    /// Particles in contact.
    pub contacts: u32,
    /// Whether a client drives it.
    pub active: bool,
}

/// The values of one instant.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// Simulated time (s).
    pub time: f64,
    /// Solver steps taken.
    pub steps: u64,
    /// The fluid (empty without fluid).
    pub fluid: FluidSnapshot,
    /// The surfaces, parallel to [`SnapshotLayout::surfaces`].
    pub surfaces: Vec<SurfaceSnapshot>,
    /// The probes.
    pub probes: Vec<ProbeSnapshot>,
    /// Force of the fluid and bodies on each wall in the last step (N; N/m
    /// in 2D), parallel to the walls of the layout.
    pub wall_forces: Vec<[f32; 3]>,
    /// Centroid of each wall's vertices (m), where its force is drawn.
    pub wall_centroids: Vec<[f32; 3]>,
}

impl<const D: usize> World<D> {
    /// The surfaces of every wall, each with the index of its wall in
    /// [`World::wall_names`].
    fn wall_surfaces(&self) -> impl Iterator<Item = (usize, &dyn Surface<D>)> {
        let particle = self.particle_walls.iter().map(|(w, s)| (*w, s.as_ref()));
        let compliant = self.compliant.iter().flat_map(|c| {
            c.surfaces
                .iter()
                .zip(&c.wall_of)
                .map(|(s, &w)| (w, s.as_ref()))
        });
        particle.chain(compliant)
    }

    /// Whether wall `wall` has a surface a [`MovingWall`] places.
    ///
    /// [`MovingWall`]: super::boundary::walls::MovingWall
    fn wall_moves(&self, wall: usize) -> bool {
        self.compliant.as_ref().is_some_and(|c| {
            c.motions
                .iter()
                .flat_map(|m| &m.surfaces)
                .any(|&s| c.wall_of[s] == wall)
        })
    }

    /// The surfaces' names, kinds and connectivity: one per wall (its faces
    /// merged, vertices numbered face after face), then one per body.
    pub fn snapshot_layout(&self) -> SnapshotLayout {
        let mut surfaces: Vec<SurfaceLayout> = self
            .wall_names
            .iter()
            .enumerate()
            .map(|(w, name)| SurfaceLayout {
                name: name.clone(),
                kind: SurfaceKind::Wall,
                cells: Vec::new(),
                vertices: 0,
                moving: self.wall_moves(w),
            })
            .collect();
        let mut offsets = vec![0u32; self.wall_names.len()];
        for (w, surface) in self.wall_surfaces() {
            let offset = offsets[w];
            surfaces[w].cells.extend(
                surface
                    .cells()
                    .into_iter()
                    .map(|c| c.into_iter().map(|i| i + offset).collect()),
            );
            offsets[w] += surface.positions().len() as u32;
            surfaces[w].vertices = offsets[w] as usize;
        }
        surfaces.extend(self.bodies.iter().map(|b| SurfaceLayout {
            name: b.body.name().to_owned(),
            kind: SurfaceKind::Body,
            cells: b.body.triangles().iter().map(|t| t.to_vec()).collect(),
            vertices: b.body.positions().len(),
            moving: true,
        }));
        SnapshotLayout {
            dimension: D,
            surfaces,
        }
    }

    /// The boundary particles (positions, and the wall index of each as a
    /// number), if the world has any.
    pub fn boundary_snapshot(&self) -> Option<(Vec<[f32; 3]>, Vec<f32>)> {
        let b = self.boundary.as_ref()?;
        Some((
            b.positions.iter().map(xyz).collect(),
            b.wall.iter().map(|&w| f32::from(w)).collect(),
        ))
    }

    /// Copies the world's current state into `out` (reusing its buffers),
    /// its surfaces in the order of [`World::snapshot_layout`].
    pub fn snapshot(&self, out: &mut Snapshot) {
        out.time = self.time;
        out.steps = self.steps;
        let f = &mut out.fluid;
        f.positions.clear();
        f.velocities.clear();
        f.densities.clear();
        if let Some(sph) = &self.fluid {
            let p = &sph.particles;
            f.positions.extend(p.positions.iter().map(xyz));
            f.velocities.extend(p.velocities.iter().map(xyz));
            f.densities.extend_from_slice(&p.densities);
            f.pressures = sph.pressures();
        } else {
            f.pressures.clear();
        }
        let walls = self.wall_names.len();
        out.surfaces
            .resize_with(walls + self.bodies.len(), Default::default);
        for s in &mut out.surfaces[..walls] {
            s.positions.clear();
        }
        for (w, surface) in self.wall_surfaces() {
            out.surfaces[w]
                .positions
                .extend(surface.positions().iter().map(xyz));
        }
        out.wall_centroids.clear();
        for s in &mut out.surfaces[..walls] {
            let n = s.positions.len();
            s.velocities.clear();
            s.velocities.resize(n, [0.0; 3]);
            s.pressures.clear();
            s.pressures.resize(n, 0.0);
            let mut sum = [0.0f32; 3];
            for p in &s.positions {
                for k in 0..3 {
                    sum[k] += p[k];
                }
            }
            out.wall_centroids
                .push(sum.map(|c| if n > 0 { c / n as f32 } else { 0.0 }));
        }
        let (origin, period) = self.periodic_box();
        for (s, b) in out.surfaces[walls..].iter_mut().zip(&self.bodies) {
            // A body drifting along a periodic axis is drawn inside the domain.
            let shift = b.home_shift(origin, period);
            let body = &b.body;
            s.positions.clear();
            s.positions
                .extend(body.positions().iter().map(|x| xyz(&(x + shift))));
            s.velocities.clear();
            s.velocities.extend(body.velocities().iter().map(xyz));
            s.pressures.clear();
            s.pressures.extend_from_slice(body.vertex_pressure());
        }
        out.wall_forces.clear();
        out.wall_forces.extend(self.wall_forces.iter().map(xyz));
        out.probes.clear();
        out.probes.extend(self.probes.iter().map(|p| ProbeSnapshot {
            position: xyz(&p.position),
            target: xyz(&p.target),
            device: xyz(&p.target),
            radius: p.radius,
            force: xyz(&p.contact.force),
            contacts: p.contact.contacts as u32,
            active: p.active,
        }));
    }
}
