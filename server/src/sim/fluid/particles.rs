//! The fluid particle set: struct of arrays, reordered by grid cell.

use crate::sim::grid::permute;
use crate::sim::{Real, VecD};
use rayon::prelude::*;

/// The fluid particles, struct of arrays, reordered by grid cell each step.
#[derive(Clone, Debug, Default)]
pub struct FluidParticles<const D: usize> {
    /// Positions `r_i` (m).
    pub positions: Vec<VecD<D>>,
    /// Velocities `v_i` (m/s).
    pub velocities: Vec<VecD<D>>,
    /// Densities `ρ_i` (kg/m³), evolved by the continuity equation (5).
    pub densities: Vec<Real>,
    /// Accelerations `dv_i/dt` of the last force evaluation (m/s²).
    pub accelerations: Vec<VecD<D>>,
    /// Density rates `dρ_i/dt` of the last force evaluation (kg/m³/s).
    pub density_rates: Vec<Real>,
    /// Permanent particle identifiers, carried through the reordering.
    pub ids: Vec<u32>,
    /// Mass of every fluid particle `m = ρ0 Δx^D` (kg).
    pub mass: Real,
}

impl<const D: usize> FluidParticles<D> {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Appends a particle at rest.
    pub fn push(&mut self, position: VecD<D>, density: Real) {
        self.ids.push(self.positions.len() as u32);
        self.positions.push(position);
        self.velocities.push(VecD::<D>::zeros());
        self.densities.push(density);
        self.accelerations.push(VecD::<D>::zeros());
        self.density_rates.push(0.0);
    }

    /// Reorders every per-particle array by `order` (from [`CellGrid::rebuild`]).
    pub fn reorder(&mut self, order: &[u32], scratch: &mut Scratch<D>) {
        permute(&mut self.positions, order, &mut scratch.vectors);
        permute(&mut self.velocities, order, &mut scratch.vectors);
        permute(&mut self.accelerations, order, &mut scratch.vectors);
        permute(&mut self.densities, order, &mut scratch.scalars);
        permute(&mut self.density_rates, order, &mut scratch.scalars);
        permute(&mut self.ids, order, &mut scratch.indices);
    }

    /// Total kinetic energy `Σ ½ m v²` (J, or J/m in 2D).
    pub fn kinetic_energy(&self) -> f64 {
        let m = self.mass as f64;
        self.velocities
            .par_iter()
            .map(|v| 0.5 * m * v.norm_squared() as f64)
            .sum()
    }

    /// Total linear momentum `Σ m v`.
    pub fn momentum(&self) -> VecD<D> {
        let m = self.mass;
        self.velocities
            .iter()
            .fold(VecD::<D>::zeros(), |acc, v| acc + v * m)
    }
}

/// Reusable buffers for reordering.
#[derive(Clone, Debug, Default)]
pub struct Scratch<const D: usize> {
    vectors: Vec<VecD<D>>,
    scalars: Vec<Real>,
    indices: Vec<u32>,
}
