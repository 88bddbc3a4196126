//! Laminar viscosity of Morris et al. (1997) in Monaghan's (2005) form:
//! `a_i = 2(d+2) ν Σ_j (m/ρ_j) (v_ij·r_ij)/(r_ij² + 0.01h²) ∇W_ij`, with
//! `ν` the kinematic viscosity (m²/s) and `d` the dimension. It conserves
//! linear and angular momentum and damps approaching and receding pairs
//! alike. The walls are free-slip (no boundary term).

use super::neighbours::{MIN_CHUNK, PairList};
use crate::sim::grid::GridSpec;
use crate::sim::{Real, VecD};
use rayon::prelude::*;

/// Adds the viscous acceleration to `accelerations`, over the fluid pairs
/// of `pairs` (built at the current positions). `volume` is `V = m/ρ0`,
/// `rho_hat` the density ratios `ρ_j/ρ0`, `h` the smoothing length; pair
/// separations take the periodic image of `spec`.
#[allow(clippy::too_many_arguments)]
pub fn add_viscosity<const D: usize>(
    nu: Real,
    h: Real,
    volume: Real,
    spec: &GridSpec<D>,
    pairs: &PairList<D>,
    positions: &[VecD<D>],
    velocities: &[VecD<D>],
    rho_hat: &[Real],
    accelerations: &mut [VecD<D>],
) {
    if nu == 0.0 {
        return;
    }
    let coefficient = 2.0 * (D as Real + 2.0) * nu * volume;
    let eps = 0.01 * h * h;
    let period = spec.period();
    let periodic = spec.periodic.contains(&true);
    accelerations
        .par_iter_mut()
        .enumerate()
        .with_min_len(MIN_CHUNK)
        .for_each(|(i, a)| {
            let (xi, vi) = (positions[i], velocities[i]);
            let (j, _, g) = pairs.of(i);
            let mut sum = VecD::<D>::zeros();
            for (&j, gij) in j.iter().zip(g) {
                let j = j as usize;
                let mut r = xi - positions[j];
                if periodic {
                    for k in (0..D).filter(|&k| spec.periodic[k]) {
                        r[k] -= (r[k] / period[k]).round() * period[k];
                    }
                }
                let vr = (vi - velocities[j]).dot(&r);
                sum += gij * (vr / ((r.norm_squared() + eps) * rho_hat[j]));
            }
            *a += sum * coefficient;
        });
}
