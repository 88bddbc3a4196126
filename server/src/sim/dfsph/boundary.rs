//! Static boundary particles with the volumes of Akinci et al. (2012),
//! "Versatile rigid-fluid coupling for incompressible SPH": each boundary
//! particle `k` stands for the volume `V_k = 1 / Σ_l W_kl` (sum over the
//! boundary particles `l`, itself included), so a densely sampled wall
//! counts no more than a sparse one. A fluid particle `i` near the wall
//! gains `ρ0 V_k W_ik` in its summed density.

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
