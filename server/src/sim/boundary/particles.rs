//! Classic boundary particles (the paper's dam walls, Fig. 1): static
//! particles on the wall surfaces that repel fluid particles with the
//! Lennard-Jones-like force of Monaghan (1994), the reference the paper
//! follows for its dam break.
//!
//! A boundary particle `k` at distance `r < r0` from fluid particle `i`
//! gives it the acceleration
//! `a = D [(r0/r)^p1 − (r0/r)^p2] r_ik / r²` with `p1 = 12`, `p2 = 4`,
//! `D = 5 g H`, which Monaghan writes as "the square of the largest velocity"
//! scale: here `D = 2.5 v_max²` with `v_max = c_s/10` from the rule under
//! eq. (9), which equals `5 g H` when `v_max² = 2 g H`. Boundary particles
//! take no part in the density or pressure sums, so walls are free-slip and
//! the continuity density (eq. 5) is not depleted next to them. They are
//! placed at half the fluid spacing so no fluid particle fits between two.

use crate::sim::boundary::compliant::STABLE_DT_SAFETY;
use crate::sim::grid::{CellGrid, GridSpec, permute};
use crate::sim::{Real, VecD};
use rayon::prelude::*;

/// Exponents and strength of the repulsion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Repulsion {
    /// Cut-off and zero-force distance `r0` (m).
    pub r0: Real,
    /// Strength `D` (m²/s²).
    pub strength: Real,
}

impl Repulsion {
    /// Acceleration on a fluid particle at separation `r` (fluid minus
    /// boundary) with `|r| < r0`.
    #[inline]
    pub fn acceleration<const D: usize>(&self, r: &VecD<D>, r2: Real) -> VecD<D> {
        let s2 = self.r0 * self.r0 / r2;
        let s4 = s2 * s2;
        let s12 = s4 * s4 * s4;
        r * (self.strength * (s12 - s4) / r2)
    }

    /// Squared angular frequency `ω² = |da/dr| = D (13 s^12 − 5 s^4)/r²`,
    /// `s = r0/r`, of a fluid particle held at separation `r` (`r² = r2`)
    /// by the repulsion: its stiffness per unit mass (1/s²).
    #[inline]
    pub fn stiffness(&self, r2: Real) -> Real {
        let s2 = self.r0 * self.r0 / r2;
        let s4 = s2 * s2;
        let s12 = s4 * s4 * s4;
        self.strength * (13.0 * s12 - 5.0 * s4) / r2
    }
}

/// Static boundary particles, binned once in their own grid.
#[derive(Clone, Debug)]
pub struct BoundaryParticles<const D: usize> {
    /// Positions in grid order (m).
    pub positions: Vec<VecD<D>>,
    /// Index of the wall each particle belongs to, in grid order.
    pub wall: Vec<u16>,
    /// Number of walls (reaction totals are reported per wall).
    pub wall_count: usize,
    /// The repulsion law.
    pub repulsion: Repulsion,
    /// Largest [`Repulsion::stiffness`] over the pairs of the last
    /// evaluation (1/s²), zero when no fluid particle was within `r0`.
    pub stiffest: Real,
    grid: CellGrid<D>,
}

impl<const D: usize> BoundaryParticles<D> {
    /// Bins `positions` (with their wall indices) in a grid of the given
    /// geometry, whose cell size must be at least `repulsion.r0`.
    pub fn new(
        positions: Vec<VecD<D>>,
        wall: Vec<u16>,
        spec: GridSpec<D>,
        repulsion: Repulsion,
    ) -> Self {
        let mut grid = CellGrid::new(spec);
        grid.rebuild(&positions);
        let mut positions = positions;
        let mut wall = wall;
        permute(&mut positions, grid.order(), &mut Vec::new());
        permute(&mut wall, grid.order(), &mut Vec::new());
        let wall_count = wall.iter().map(|&w| w as usize + 1).max().unwrap_or(0);
        Self {
            positions,
            wall,
            wall_count,
            repulsion,
            stiffest: 0.0,
            grid,
        }
    }

    /// The repulsion's step limit at the stiffest pair of the last
    /// evaluation, `dt < 0.25·2/ω` ([`STABLE_DT_SAFETY`], as for every
    /// penalty contact), infinite when none was in range (s). The force
    /// criterion alone let a particle step from outside `r0` deep into the
    /// `(r0/r)^12` wall at a low sound speed and `cfl = 1`.
    pub fn dt_limit(&self) -> f64 {
        if self.stiffest > 0.0 {
            2.0 * STABLE_DT_SAFETY / f64::from(self.stiffest).sqrt()
        } else {
            f64::INFINITY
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

    /// Adds the repulsion acceleration of every boundary particle to the
    /// fluid particles' `accelerations` (the external term of eq. 4) and
    /// returns the force of the fluid on each wall (N; N/m in 2D):
    /// the opposite of `m_fluid · a` summed per wall; records the stiffest
    /// pair ([`Self::stiffest`]).
    pub fn add_accelerations(
        &mut self,
        fluid_positions: &[VecD<D>],
        fluid_mass: Real,
        accelerations: &mut [VecD<D>],
    ) -> Vec<VecD<D>> {
        let rep = self.repulsion;
        let walls = self.wall_count;
        let (grid, positions, wall) = (&self.grid, &self.positions, &self.wall);
        let (totals, stiffest) = accelerations
            .par_iter_mut()
            .zip(fluid_positions.par_iter())
            .with_min_len(256)
            .fold(
                || (vec![VecD::<D>::zeros(); walls], 0.0 as Real),
                |(mut totals, mut stiffest), (acc, x)| {
                    grid.for_each_within(positions, x, rep.r0, |k, r| {
                        let r2 = r.norm_squared().max(1e-12 * rep.r0 * rep.r0);
                        let a = rep.acceleration(&r, r2);
                        *acc += a;
                        totals[wall[k] as usize] -= a * fluid_mass;
                        stiffest = stiffest.max(rep.stiffness(r2));
                    });
                    (totals, stiffest)
                },
            )
            .reduce(
                || (vec![VecD::<D>::zeros(); walls], 0.0),
                |(mut a, sa), (b, sb)| {
                    a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                    (a, sa.max(sb))
                },
            );
        self.stiffest = stiffest;
        totals
    }
}
