//! Static boundary particles with the volumes of Akinci et al. (2012),
//! "Versatile rigid-fluid coupling for incompressible SPH": each boundary
//! particle `k` stands for the volume `V_k = 1 / Σ_l W_kl` (sum over the
//! boundary particles `l`, itself included), so a densely sampled wall
//! counts no more than a sparse one. A fluid particle `i` near the wall
//! gains `ρ0 V_k W_ik` in its summed density.

use crate::sim::fluid::SolidPose;
use crate::sim::grid::{CellGrid, GridSpec, permute};
use crate::sim::kernel::CubicSpline;
use crate::sim::{Real, VecD};
use rayon::prelude::*;

/// Boundary particles binned once into their own grid (walls are static).
#[derive(Clone, Debug)]
pub struct StaticBoundary<const D: usize> {
    /// Positions (m), in grid order.
    pub positions: Vec<VecD<D>>,
    /// Akinci volumes `V_k` (m^D), in grid order.
    pub volumes: Vec<Real>,
    /// Wall index of each particle, in grid order.
    pub wall: Vec<u16>,
    /// Their neighbour grid.
    pub grid: CellGrid<D>,
}

impl<const D: usize> StaticBoundary<D> {
    /// Bins `positions` (with their wall indices) into a grid of geometry
    /// `spec` and computes their Akinci volumes.
    pub fn new(
        mut positions: Vec<VecD<D>>,
        mut wall: Vec<u16>,
        kernel: &CubicSpline<D>,
        spec: GridSpec<D>,
    ) -> Self {
        assert_eq!(positions.len(), wall.len(), "one wall index per particle");
        let mut grid = CellGrid::new(spec);
        grid.rebuild(&positions);
        permute(&mut positions, grid.order(), &mut Vec::new());
        permute(&mut wall, grid.order(), &mut Vec::new());
        let volumes = akinci_volumes(&positions, &grid, kernel);
        Self {
            positions,
            volumes,
            wall,
            grid,
        }
    }

    /// Number of boundary particles.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

/// `V_k = 1 / Σ_l W(x_k − x_l)` over the boundary particles binned in `grid`
/// (Akinci et al. 2012, eq. 4 with the rest density factored out).
pub fn akinci_volumes<const D: usize>(
    positions: &[VecD<D>],
    grid: &CellGrid<D>,
    kernel: &CubicSpline<D>,
) -> Vec<Real> {
    positions
        .par_iter()
        .map(|p| {
            let mut sum = 0.0;
            grid.for_each_within(positions, p, kernel.support(), |_, r| {
                sum += kernel.w(r.norm())
            });
            1.0 / sum
        })
        .collect()
}

/// Boundary particles of rigid solids that move through the fluid (the
/// haptic probes), with Akinci volumes like [`StaticBoundary`]'s: each
/// solid is a set of samples at fixed offsets from its centre, placed at
/// the solid's pose and binned again at every neighbour rebuild. The
/// pressure of both solves pushes on them, and the reaction summed per
/// solid is the fluid's force on it ([`super::Dfsph::solid_forces`]).
#[derive(Clone, Debug)]
pub struct MovingBoundary<const D: usize> {
    /// Offset of each sample from its solid's centre (m), in grid order.
    offsets: Vec<VecD<D>>,
    /// Solid of each sample, in grid order.
    owner: Vec<u16>,
    /// Akinci volumes `V_k` among the samples of the same solid (m^D), in
    /// grid order.
    pub volumes: Vec<Real>,
    /// Positions at the last rebuild (m), in grid order.
    pub positions: Vec<VecD<D>>,
    /// Their neighour grid.
    pub grid: CellGrid<D>,
    /// Pose of each solid for the next rebuild and solve.
    poses: Vec<SolidPose<D>>,
    /// Scratch of the reorders.
    scratch: (Vec<VecD<D>>, Vec<u16>, Vec<Real>),
}

impl<const D: usize> MovingBoundary<D> {
    /// No solids, in a grid of geometry `spec`.
    pub fn new(spec: GridSpec<D>) -> Self {
        Self {
            offsets: Vec::new(),
            owner: Vec::new(),
            volumes: Vec::new(),
            positions: Vec::new(),
            grid: CellGrid::new(spec),
            poses: Vec::new(),
            scratch: Default::default(),
        }
    }

    /// Adds a solid sampled at `offsets` from its centre, which starts at
    /// `pose`, and returns its index. Its samples' Akinci volumes are
    /// computed among themselves (a solid's sampling does not change).
    pub fn add(
        &mut self,
        offsets: Vec<VecD<D>>,
        pose: SolidPose<D>,
        kernel: &CubicSpline<D>,
    ) -> usize {
        let solid = self.poses.len();
        let own = StaticBoundary::new(
            offsets.iter().map(|o| pose.position + o).collect(),
            vec![0; offsets.len()],
            kernel,
            *self.grid.spec(),
        );
        self.offsets
            .extend(own.positions.iter().map(|x| x - pose.position));
        self.volumes.extend(own.volumes);
        self.owner
            .extend(std::iter::repeat_n(solid as u16, offsets.len()));
        self.poses.push(pose);
        self.place();
        solid
    }

    /// Number of boundary samples of all solids.
    pub fn len(&self) -> usize {
        self.offsets.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.offsets.is_empty()
    }

    /// Sets the pose of solid `solid` (numbered in the order they were
    /// added) for the next rebuild and solve.
    pub fn set_pose(&mut self, solid: usize, pose: SolidPose<D>) {
        self.poses[solid] = pose;
    }

    /// Places every sample at its solid's current pose and bins them.
    pub(super) fn place(&mut self) {
        let Self {
            offsets,
            owner,
            volumes,
            positions,
            grid,
            poses,
            scratch,
            ..
        } = self;
        positions.clear();
        positions.extend(
            offsets
                .iter()
                .zip(owner.iter())
                .map(|(o, &s)| poses[s as usize].position + o),
        );
        grid.rebuild(positions);
        let order = grid.order();
        permute(positions, order, &mut scratch.0);
        permute(offsets, order, &mut scratch.0);
        permute(owner, order, &mut scratch.1);
        permute(volumes, order, &mut scratch.2);
    }

    /// Velocity of sample `k` (m/s).
    #[inline]
    pub(super) fn velocity(&self, k: usize) -> VecD<D> {
        self.poses[self.owner[k] as usize].velocity
    }

    /// Solid of sample `k`.
    #[inline]
    pub(super) fn owner(&self, k: usize) -> usize {
        self.owner[k] as usize
    }

    /// Number of solids.
    pub fn solid_count(&self) -> usize {
        self.poses.len()
    }
}
