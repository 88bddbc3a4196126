//! Laminar viscosity of Morris et al. (1997) in Monaghan's (2005) form:
//! `a_i = 2(d+2) ν Σ_j (m/ρ_j) (v_ij·r_ij)/(r_ij² + 0.01h²) ∇W_ij`, with
//! `ν` the kinematic viscosity (m²/s) and `d` the dimension. It conserves
//! linear and angular momentum and damps approaching and receding pairs
//! alike. The walls are free-slip (no boundary term).

use super::lanes::{Quad, ViscousFields};
use super::neighbours::{MIN_CHUNK, PairList};
use crate::sim::grid::GridSpec;
use crate::sim::{Real, VecD};
use rayon::prelude::*;

/// Adds the viscous acceleration to `accelerations`, over the fluid pairs
/// of `pairs` (built at the current positions). `volume` is `V = m/ρ0`,
/// `rho_hat` the density ratios `ρ_j/ρ0`, `h` the smoothing length; pair
/// separations take the nearest periodic image of `spec`. `lanes` keeps
/// the positions and velocities in lanes ([`Quad`]) between calls.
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
    lanes: &mut [Vec<Quad>; 2],
) {
    if nu == 0.0 {
        return;
    }
    let coefficient = 2.0 * (D as Real + 2.0) * nu * volume;
    let eps = 0.01 * h * h;
    let period = VecD::<D>::from_fn(|k, _| {
        if spec.periodic[k] {
            spec.period()[k]
        } else {
            0.0
        }
    });
    let inv_period = period.map(|l| if l > 0.0 { 1.0 / l } else { 0.0 });
    let wrap = (Quad::from_vec(&period), Quad::from_vec(&inv_period));
    let [x, v] = lanes;
    x.clear();
    x.extend(positions.iter().map(Quad::from_vec));
    v.clear();
    v.extend(velocities.iter().map(Quad::from_vec));
    let fields = ViscousFields {
        x,
        v,
        rho: rho_hat,
        eps,
        wrap,
    };
    accelerations
        .par_iter_mut()
        .enumerate()
        .with_min_len(MIN_CHUNK)
        .for_each(|(i, a)| {
            let sum = pairs.of(i).viscous_sum(&fields, i);
            *a += sum.vec::<D>() * coefficient;
        });
}
