//! The `[solver]` section ([`SphParameters`]): its value checks and the
//! step-bound rule `solver.dt_min ≤ solver.dt_max`.

use super::error::{SceneError, SceneText, invalid, not_positive, positive};
use super::rules::Breach;
use crate::sim::fluid::SphParameters;

/// Checks the solver parameters every world uses: positive step bound,
/// Courant number, smoothing ratio and Tait exponent, `cfl ≤ 1`, the
/// artificial viscosity's `α`, `β` (eq. 7) in `[0, 10]`, and DFSPH's
/// relaxation in `(0, 1]`.
pub(super) fn check(at: SceneText<'_>, p: &SphParameters) -> Result<(), SceneError> {
    positive(at, "solver.dt_max", p.dt_max)?;
    positive(at, "solver.cfl", p.cfl as f64)?;
    positive(at, "solver.h_over_spacing", p.h_over_spacing as f64)?;
    positive(at, "solver.gamma", p.gamma as f64)?;
    if p.cfl > 1.0 {
        return Err(invalid(
            at,
            "solver.cfl",
            format!(
                "{} exceeds 1; the leapfrog is unstable beyond it, use ≤ 0.4",
                p.cfl
            ),
        ));
    }
    if !(0.0..=10.0).contains(&p.alpha) || !(0.0..=10.0).contains(&p.beta) {
        return Err(invalid(
            at,
            "solver.alpha",
            "α and β must lie in [0, 10]".into(),
        ));
    }
    if !(p.relaxation > 0.0 && p.relaxation <= 1.0) {
        return Err(invalid(
            at,
            "solver.relaxation",
            format!(
                "{} is outside (0, 1]; ω λ_max < 2 keeps the Jacobi solve contractive (0.3 at h_over_spacing = 1.3, 0.5 at 1.0)",
                p.relaxation
            ),
        ));
    }
    Ok(())
}

/// `solver.dt_min` is positive and at most `solver.dt_max`: the bound every
/// other stability rule measures against.
pub(super) fn dt_min_within_dt_max(p: &SphParameters) -> Option<Breach> {
    if let Some(limit) = not_positive(p.dt_min) {
        return Some(Breach {
            key: "solver.dt_min".into(),
            limit,
            holds: None,
        });
    }
    (p.dt_min > p.dt_max).then(|| Breach {
        key: "solver.dt_min".into(),
        limit: format!("{} s exceeds solver.dt_max = {} s", p.dt_min, p.dt_max),
        holds: Some("use at most dt_max".into()),
    })
}
