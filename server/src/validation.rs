//! Reference data and error measures shared by the validation tests and the
//! accuracy study: the Martin & Moyce (1952) dam-break surge front, the
//! hydrostatic pressure profile of a tank at rest (`p = ρ0 g d`) and the
//! density error of a step.

use crate::sim::fluid::{Fluid, PressureSolve};
use crate::sim::world::World;
use crate::sim::{Real, VecD};

/// The experimental reference file (copied from the project's shared
/// reference data), embedded so tests and studies need no path.
pub const DAM_BREAK_CSV: &str = include_str!("../data/dam-break-data.csv");

/// One experimental point: `T = t·sqrt(2g/a)`, `Z = x_front/a`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrontPoint {
    /// Dimensionless time.
    pub t: f64,
    /// Dimensionless front position, from the wall behind the column.
    pub z: f64,
}

/// The points of one `source` of the reference CSV (e.g.
/// `martin_moyce_n2_2_a1.125in`), in time order.
pub fn reference_front(source: &str) -> Vec<FrontPoint> {
    let mut pts: Vec<FrontPoint> = DAM_BREAK_CSV
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let mut it = l.split(',');
            let (s, t, z) = (it.next()?, it.next()?, it.next()?);
            if s != source {
                return None;
            }
            Some(FrontPoint {
                t: t.trim().parse().ok()?,
                z: z.trim().parse().ok()?,
            })
        })
        .collect();
    pts.sort_by(|a, b| a.t.total_cmp(&b.t));
    pts
}

/// Martin & Moyce's column of `n² = 2` (height twice the width).
pub fn martin_moyce() -> Vec<FrontPoint> {
    reference_front("martin_moyce_n2_2_a1.125in")
}

/// Surge-front position along axis 0 (m): the largest particle coordinate
/// plus half a spacing (the particle's own extent), measured from `wall_x`,
/// the inner face of the wall behind the column. Only particles within
/// `floor_band` of the floor (the lowest axis-`D−1` coordinate) count, so
/// the front is the leading edge on the floor as in the experiment.
pub fn surge_front<const D: usize>(
    world: &World<D>,
    wall_x: f64,
    floor_y: f64,
    floor_band: f64,
) -> f64 {
    let Some(sph) = &world.fluid else {
        return 0.0;
    };
    let max_x = sph
        .particles
        .positions
        .iter()
        .filter(|p| (p[D - 1] as f64) < floor_y + floor_band)
        .map(|p| p[0] as f64)
        .fold(f64::NEG_INFINITY, f64::max);
    max_x + 0.5 * sph.spacing as f64 - wall_x
}

/// Linear interpolation of a time series `(t, z)` at `t`; `None` outside it.
pub fn interpolate(series: &[FrontPoint], t: f64) -> Option<f64> {
    series.windows(2).find_map(|w| {
        (w[0].t <= t && t <= w[1].t).then(|| {
            let f = (t - w[0].t) / (w[1].t - w[0].t).max(f64::MIN_POSITIVE);
            w[0].z + f * (w[1].z - w[0].z)
        })
    })
}

/// Largest relative error `|Z_sim − Z_ref| / Z_ref` over the reference
/// points with `t_min ≤ T ≤ t_max`, the simulated series interpolated at
/// each; `None` if the simulation does not cover them.
pub fn max_front_error(
    simulated: &[FrontPoint],
    reference: &[FrontPoint],
    t_min: f64,
    t_max: f64,
) -> Option<f64> {
    reference
        .iter()
        .filter(|p| p.t >= t_min && p.t <= t_max)
        .map(|p| interpolate(simulated, p.t).map(|z| (z - p.z).abs() / p.z))
        .try_fold(0.0f64, |acc, e| e.map(|e| acc.max(e)))
}

/// What the fluid method's last step did to the density: the method's own
/// [`PressureSolve`] (DFSPH's iterations and the compression of its summed
/// densities), or, for a method without a pressure solve (WCSPH, whose
/// densities come from the continuity equation, eq. 5), no iterations and
/// the same measure of its densities: the mean over all particles of the
/// compression `max(ρ_i/ρ0 − 1, 0)` and the largest `ρ_i/ρ0 − 1` (0 if
/// none is compressed). Expansion is not counted, as DFSPH does not: a
/// summed density is short of `ρ0` at a free surface by construction.
pub fn step_density_error<const D: usize>(fluid: &Fluid<D>, rho0: f64) -> PressureSolve {
    if let Some(solve) = fluid.method.get().pressure_solve() {
        return solve;
    }
    let densities = &fluid.particles.densities;
    let (sum, max) = densities.iter().fold((0.0f64, 0.0f64), |(s, m), &rho| {
        let e = (f64::from(rho) / rho0 - 1.0).max(0.0);
        (s + e, m.max(e))
    });
    PressureSolve {
        mean_density_error: (sum / densities.len().max(1) as f64) as Real,
        max_density_error: max as Real,
        ..PressureSolve::default()
    }
}

/// Mean pressure per depth bin of a fluid at rest in a box tank, summed over
/// the steps it samples (a gauge that averages over time, as a pressure tap
/// does), to compare with the hydrostatic `p = ρ0 g d`.
///
/// Only particles at least `3h` from the side walls count (axes `0..D−1`;
/// axis `D−1` points up), at depths `d` below the free surface
/// ([`free_surface`]: where the fluid's colour field falls to one half)
/// from a quarter of the column down to `2h` above the floor: the walls'
/// and the surface's neighbourhoods, where the kernel is cut, are left out.
#[derive(Clone, Debug)]
pub struct HydrostaticProfile<const D: usize> {
    tank_min: VecD<D>,
    tank_max: VecD<D>,
    pressure: Vec<f64>,
    depth: Vec<f64>,
    count: Vec<usize>,
}

/// One depth bin of a [`HydrostaticProfile`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct DepthBin {
    /// Mean depth below the free surface of the samples (m).
    pub depth: f64,
    /// Mean pressure of the samples (Pa).
    pub pressure: f64,
    /// `ρ0 g d` at the mean depth (Pa).
    pub hydrostatic: f64,
    /// `(p − ρ0 g d) / (ρ0 g d)`.
    pub error: f64,
    /// Particle samples in the bin, over all steps added.
    pub samples: usize,
}

impl<const D: usize> HydrostaticProfile<D> {
    /// `bins` empty depth bins for the tank `tank_min`..`tank_max` (m; the
    /// floor at `tank_min[D−1]`).
    pub fn new(bins: usize, tank_min: VecD<D>, tank_max: VecD<D>) -> Self {
        Self {
            tank_min,
            tank_max,
            pressure: vec![0.0; bins],
            depth: vec![0.0; bins],
            count: vec![0; bins],
        }
    }

    /// Adds the fluid's current pressures ([`Fluid::pressures`]).
    pub fn add(&mut self, fluid: &Fluid<D>) {
        let h = fluid.kernel().h();
        let margin = 3.0 * h;
        let (lo, hi) = (self.tank_min, self.tank_max);
        let interior = |x: &VecD<D>| clear_of_side_walls(x, lo, hi, margin);
        let p = &fluid.particles;
        let floor = lo[D - 1];
        let Some(surface) = free_surface(fluid, lo, hi, margin) else {
            return;
        };
        let column = surface - floor;
        let (d_lo, d_hi) = (0.25 * column, column - 2.0 * h);
        if d_hi <= d_lo {
            return;
        }
        let bins = self.count.len();
        for (x, pr) in p.positions.iter().zip(&fluid.pressures()) {
            let d = surface - x[D - 1];
            if !interior(x) || d < d_lo || d >= d_hi {
                continue;
            }
            let b = (((d - d_lo) / (d_hi - d_lo) * bins as Real) as usize).min(bins - 1);
            self.pressure[b] += f64::from(*pr);
            self.depth[b] += f64::from(d);
            self.count[b] += 1;
        }
    }

    /// The bins with at least `min_samples` samples, shallowest first,
    /// against `ρ0 g d` (`rho0` in kg/m³, `g` the magnitude of gravity in
    /// m/s²).
    pub fn bins(&self, rho0: f64, g: f64, min_samples: usize) -> Vec<DepthBin> {
        (0..self.count.len())
            .filter(|&b| self.count[b] >= min_samples.max(1))
            .map(|b| {
                let n = self.count[b] as f64;
                let (pressure, depth) = (self.pressure[b] / n, self.depth[b] / n);
                let hydrostatic = rho0 * g * depth;
                DepthBin {
                    depth,
                    pressure,
                    hydrostatic,
                    error: (pressure - hydrostatic) / hydrostatic,
                    samples: self.count[b],
                }
            })
            .collect()
    }
}

/// Whether `x` lies at least `margin` (m) inside the side walls of the box
/// tank `lo`..`hi` (axes `0..D−1`; axis `D−1` points up).
fn clear_of_side_walls<const D: usize>(
    x: &VecD<D>,
    lo: VecD<D>,
    hi: VecD<D>,
    margin: Real,
) -> bool {
    (0..D - 1).all(|k| x[k] > lo[k] + margin && x[k] < hi[k] - margin)
}

/// Height (m, along axis `D−1`) of the free surface of a fluid at rest in
/// the box tank `lo`..`hi`: where its colour field `c(x) = Σ_j Δx^D W(|x −
/// x_j|)` (1 in the bulk, each particle holding the volume `Δx^D` it was
/// built with) falls to one half, as a continuum's does at its boundary,
/// found by bisection above `3^(D−1)` points of the tank's interior (at
/// least `margin` from the side walls) and averaged. Method-independent: a
/// lattice's surface is half a spacing above its top layer (within 0.5 %
/// of a spacing for `h/Δx` in `[1, 2]`), and a summation density's top
/// layer, which settles closer to the one below, is found where its
/// volume is. `None` without interior particles.
pub fn free_surface<const D: usize>(
    fluid: &Fluid<D>,
    lo: VecD<D>,
    hi: VecD<D>,
    margin: Real,
) -> Option<Real> {
    let kernel = fluid.kernel();
    let support = kernel.support();
    let volume = fluid.spacing.powi(D as i32);
    let positions = &fluid.particles.positions;
    let top = positions
        .iter()
        .filter(|x| clear_of_side_walls(x, lo, hi, margin))
        .map(|x| x[D - 1])
        .fold(Real::MIN, Real::max);
    if top == Real::MIN {
        return None;
    }
    // Only particles within a support of the bisection's range count.
    let (z_lo, z_hi) = (top - support, top + support);
    let near: Vec<&VecD<D>> = positions
        .iter()
        .filter(|x| x[D - 1] > z_lo - support)
        .collect();
    let colour = |at: &VecD<D>| -> Real {
        near.iter()
            .map(|x| kernel.w((at - *x).norm()))
            .sum::<Real>()
            * volume
    };
    let columns = 3usize.pow(D as u32 - 1);
    let mut sum = 0.0;
    for c in 0..columns {
        let mut at = VecD::<D>::zeros();
        let mut rest = c;
        for k in 0..D - 1 {
            let (a, b) = (lo[k] + margin, hi[k] - margin);
            at[k] = a + (b - a) * (0.25 + 0.25 * (rest % 3) as Real);
            rest /= 3;
        }
        let (mut below, mut above) = (z_lo, z_hi);
        for _ in 0..30 {
            at[D - 1] = 0.5 * (below + above);
            if colour(&at) > 0.5 {
                below = at[D - 1];
            } else {
                above = at[D - 1];
            }
        }
        sum += 0.5 * (below + above);
    }
    Some(sum / columns as Real)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_has_martin_moyce_points_between_t1_and_t3() {
        let mm = martin_moyce();
        assert_eq!(mm.len(), 10);
        assert_eq!(mm.iter().filter(|p| p.t >= 1.0 && p.t <= 3.0).count(), 4);
        assert!(mm.windows(2).all(|w| w[1].z > w[0].z));
    }

    /// The 2D dam-break column held by a wall at `x = a`, as the study's
    /// tank: built in hydrostatic equilibrium (densities from `ρ0 g d` by
    /// the equation of state), so its profile before any step is `ρ0 g d`
    /// up to the colour field's surface, half a spacing above the top
    /// layer (the block's top) within a small fraction of a spacing.
    #[test]
    fn profile_of_a_column_built_at_rest_is_rho_g_depth() {
        let overrides = [
            "fluid.spacing=0.005".to_owned(),
            "walls.0.model=particles".to_owned(),
            "walls.0.max=[0.1,0.3]".to_owned(),
        ];
        let loaded = crate::scene::builtin("dam_break_2d", &overrides).unwrap();
        let world = crate::scene::build_world::<2>(&loaded).unwrap();
        let fluid = world.fluid.as_ref().unwrap();
        let mut profile =
            HydrostaticProfile::<2>::new(5, VecD::<2>::zeros(), VecD::<2>::new(0.1, 0.3));
        profile.add(fluid);
        let bins = profile.bins(1000.0, 9.81, 1);
        assert_eq!(bins.len(), 5, "{bins:?}");
        for b in &bins {
            assert!(b.error.abs() < 1e-3, "{b:?}");
            assert!(b.depth > 0.25 * 0.2 && b.depth < 0.2, "{b:?}");
        }
        // WCSPH: no iterations; the compression of the densities, largest
        // at the floor: (1 + ρ0 g H / B)^(1/7) − 1 with H the column.
        let e = step_density_error(fluid, 1000.0);
        assert_eq!(e.density_iterations + e.divergence_iterations, 0);
        assert!(e.mean_density_error > 0.0 && e.max_density_error > e.mean_density_error);
        let b = fluid.eos().unwrap().b;
        let floor = (1.0 + 1000.0 * 9.81 * 0.2 / b).powf(1.0 / 7.0) - 1.0;
        assert!(
            e.max_density_error <= floor && e.max_density_error > 0.9 * floor,
            "{e:?} against {floor}"
        );
    }

    #[test]
    fn front_error_is_zero_for_the_reference_itself() {
        let mm = martin_moyce();
        assert_eq!(max_front_error(&mm, &mm, 1.0, 3.0), Some(0.0));
        let shifted: Vec<_> = mm
            .iter()
            .map(|p| FrontPoint {
                t: p.t,
                z: p.z * 1.05,
            })
            .collect();
        let e = max_front_error(&shifted, &mm, 1.0, 3.0).unwrap();
        assert!((e - 0.05).abs() < 1e-9);
    }
}
