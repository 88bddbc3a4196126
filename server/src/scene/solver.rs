//! The `[solver]` section ([`SphParameters`]): its value checks and the
//! step-bound rule `solver.dt_min ≤ solver.dt_max`.

use super::error::{SceneError, SceneText, invalid, not_positive, positive};
use super::rules::Breach;
use crate::sim::Real;
use crate::sim::fluid::SphParameters;

/// The accepted smoothing length over particle spacing `h/Δx`: the
/// shipped scenes use 1.0 (DFSPH), 1.3, 1.5 and 2.0.
pub(super) const H_OVER_SPACING: std::ops::RangeInclusive<Real> = 1.0..=2.0;

/// Checks the solver parameters every world uses: positive step bound,
/// Courant number and Tait exponent, `cfl ≤ 1`, the smoothing ratio
/// `h/Δx` in `[1, 2]` ([`H_OVER_SPACING`]), the artificial viscosity's `α`,
/// `β` (eq. 7) in `[0, 10]`, the grid's cells per support 1 or 2, DFSPH's
/// relaxation in `(0, 1]` and its neighbour skin in `[0, 1]`.
pub(super) fn check(at: SceneText<'_>, p: &SphParameters) -> Result<(), SceneError> {
    positive(at, "solver.dt_max", p.dt_max)?;
    positive(at, "solver.cfl", p.cfl as f64)?;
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
    if !H_OVER_SPACING.contains(&p.h_over_spacing) {
        return Err(invalid(
            at,
            "solver.h_over_spacing",
            format!(
                "{} is outside [{}, {}]: below 1 the kernel's support (2h) holds too few \
                 neighbours for the sums of eqs. (4)-(5) to approximate anything, above 2 the \
                 neighbours, and the cost, grow as (h/Δx)^D with nothing gained (2 already \
                 gives about 50 in 2D and 270 in 3D)",
                p.h_over_spacing,
                H_OVER_SPACING.start(),
                H_OVER_SPACING.end()
            ),
        ));
    }
    for (key, value) in [("solver.alpha", p.alpha), ("solver.beta", p.beta)] {
        if !(0.0..=10.0).contains(&value) {
            return Err(invalid(
                at,
                key,
                format!("{value} is outside [0, 10]: α and β of eq. (7) must lie in it"),
            ));
        }
    }
    if !(1..=2).contains(&p.grid_reach) {
        return Err(invalid(
            at,
            "solver.grid_reach",
            format!(
                "{} is not 1 or 2: the neighbour grid's cells are the kernel support (1, the \
                 paper's 2h grid) or half of it (2)",
                p.grid_reach
            ),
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
    if !(0.0..=1.0).contains(&p.neighbour_skin) {
        return Err(invalid(
            at,
            "solver.neighbour_skin",
            format!(
                "{} is outside [0, 1] (a fraction of the kernel support): the Verlet candidates \
                 grow as (1 + skin)^D, 8 times the pairs in 3D at 1 (0.2 measured fastest on \
                 haptic_default)",
                p.neighbour_skin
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

#[cfg(test)]
mod tests {
    /// A neighbour skin outside `[0, 1]` is refused at build, naming its
    /// key; 0 and 1 are built.
    #[test]
    fn neighbour_skin_outside_zero_to_one_is_refused() {
        let build = |skin: &str| {
            let set = format!("solver.neighbour_skin={skin}");
            let loaded = crate::scene::builtin("haptic_default", &[set]).unwrap();
            crate::scene::build(&loaded).err().map(|e| e.to_string())
        };
        for skin in ["-0.1", "1.5"] {
            let e = build(skin).expect("refused");
            assert!(e.contains("solver.neighbour_skin"), "{e}");
        }
        for skin in ["0.0", "1.0"] {
            assert_eq!(build(skin), None, "skin {skin}");
        }
    }

    /// Cells per support other than 1 and 2 are refused at load, naming the
    /// key (0 reached the grid's assertion: a panic the scene fuzzer found).
    #[test]
    fn grid_reach_other_than_one_or_two_is_refused() {
        let build = |reach: &str| {
            let set = format!("solver.grid_reach={reach}");
            let loaded = crate::scene::builtin("haptic_default", &[set]).unwrap();
            crate::scene::build(&loaded).err().map(|e| e.to_string())
        };
        for reach in ["0", "3", "-1"] {
            let e = build(reach).expect("refused");
            assert!(e.contains("solver.grid_reach"), "{e}");
        }
        for reach in ["1", "2"] {
            assert_eq!(build(reach), None, "reach {reach}");
        }
    }
}
