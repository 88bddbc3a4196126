//! The `[effects]` section: uniform body accelerations (gravity and a
//! body force, the external term `f_i` of eq. 4), their stability limit and
//! the rule for a body force with nothing to push.

use super::error::{SceneError, SceneText, vec_d};
use super::rules::{Breach, Inert, Limits, Targets};
use crate::sim::VecD;
use serde::Deserialize;

/// Uniform accelerations acting on every fluid particle (the external term
/// `f_i` of eq. 4).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EffectsSpec {
    /// Gravity (m/s²), e.g. `[0, -9.81]`; absent means none.
    #[serde(default)]
    pub gravity: Option<Vec<f64>>,
    /// Additional body force per unit mass (m/s²), e.g. the horizontal drive
    /// of the paper's tube flow; absent means none.
    #[serde(default)]
    pub body_force: Option<Vec<f64>>,
}

/// Gravity alone and the world's total body acceleration (gravity plus
/// the body force), each `None` when the scene sets none.
pub(super) fn accelerations<const D: usize>(
    at: SceneText<'_>,
    spec: &EffectsSpec,
) -> Result<(Option<VecD<D>>, Option<VecD<D>>), SceneError> {
    let gravity = match &spec.gravity {
        Some(g) => Some(vec_d::<D>(at, "effects.gravity", g)?),
        None => None,
    };
    let body_force = match &spec.body_force {
        Some(b) => Some(vec_d::<D>(at, "effects.body_force", b)?),
        None => None,
    };
    let total = match (gravity, body_force) {
        (None, None) => None,
        (g, b) => Some(g.unwrap_or(VecD::<D>::zeros()) + b.unwrap_or(VecD::<D>::zeros())),
    };
    Ok((gravity, total))
}

/// The force criterion `dt = cfl·sqrt(h/|g|)` above `solver.dt_min`:
/// `|g| ≤ h (cfl/dt_min)²`.
pub(super) fn acceleration_within_step(spec: &EffectsSpec, l: &Limits) -> Option<Breach> {
    let (g, h) = (l.body_acceleration?, l.h?);
    let (cfl, dt_min) = (l.cfl, l.dt_min);
    let g_max = h * (cfl / dt_min).powi(2);
    let key = if spec.body_force.is_some() {
        "effects.body_force"
    } else {
        "effects.gravity"
    };
    (g > g_max).then(|| Breach {
        key: key.into(),
        limit: format!(
            "a body acceleration of {g:.4e} m/s² needs a step below solver.dt_min = {dt_min:e} s: \
             the force criterion dt = cfl·sqrt(h/|g|) = {:.3e} s",
            cfl * (h / g).sqrt()
        ),
        holds: Some(format!("|g| ≤ {g_max:.4e} m/s² would hold")),
    })
}

/// Gravity or a body force with neither fluid nor a body that is ever
/// released to push (a probe is kinematic and does not count).
pub(super) fn body_force_with_nothing_to_push(spec: &EffectsSpec, t: &Targets) -> Vec<Inert> {
    if t.fluid || t.movable_bodies {
        return Vec::new();
    }
    [
        ("effects.gravity", &spec.gravity),
        ("effects.body_force", &spec.body_force),
    ]
    .into_iter()
    .filter_map(|(key, value)| {
        let value = value.as_ref()?;
        value.iter().any(|&x| x != 0.0).then(|| Inert {
            key: key.into(),
            message: format!(
                "{value:?} m/s² pushes nothing: it accelerates fluid particles and released \
                 bodies, and the scene has {}; add a `[fluid]` or a `[[bodies]]` entry with \
                 a finite `hold_until` (a probe is kinematic and feels no body force)",
                if t.bodies {
                    "no fluid and only bodies held for good (`hold_until = inf`)"
                } else {
                    "neither"
                }
            ),
        })
    })
    .collect()
}
