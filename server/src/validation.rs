//! Reference data and error measures shared by the validation tests and the
//! accuracy study: the Martin & Moyce (1952) dam-break surge front.

use crate::sim::world::World;

/// The experimental reference file (copied from the project's shared
/// reference data), embedded so tests and studies need no path.
pub const DAM_BREAK_CSV: &str = include_str!("../../docs/reference/dam-break-data.csv");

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
