//! The `[solver]` section ([`SphParameters`]): its value checks, the
//! step-bound rule `solver.dt_min ≤ solver.dt_max` and WCSPH's rule that
//! the artificial viscosity damps sound waves faster than the leapfrog
//! amplifies them.

use super::error::{SceneError, SceneText, invalid, not_positive, positive};
use super::rules::{Breach, Limits};
use crate::sim::Real;
use crate::sim::dfsph::BOUNDARY_MAX_H_OVER_SPACING;
use crate::sim::fluid::{MethodKind, SphParameters};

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
                "{} exceeds 1; the leapfrog is unstable beyond it (WCSPH needs less: \
                 cfl ≤ (α/{SOUND_DAMPING})^(1/3), 0.306 at α = 0.1)",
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

/// DFSPH's boundary particles (the particle walls' layers, the probe's
/// shells) within their reach: `h/Δx ≤` [`BOUNDARY_MAX_H_OVER_SPACING`]
/// when the implicit method's fluid has any (`boundary`), beyond which a
/// fluid at rest beside them sums over `ρ0` and erupts.
pub(super) fn dfsph_boundary_within_reach(p: &SphParameters, boundary: bool) -> Option<Breach> {
    let h = p.h_over_spacing;
    (p.method == MethodKind::Dfsph && boundary && h > BOUNDARY_MAX_H_OVER_SPACING).then(|| Breach {
        key: "solver.h_over_spacing".into(),
        limit: format!(
            "{h} exceeds {BOUNDARY_MAX_H_OVER_SPACING}, the largest at which \"dfsph\"'s \
             boundary particles (two Akinci layers behind each particle wall, two shells in \
             the probe) cover the kernel's support: beyond it a fluid at rest beside them \
             sums over ρ0 (5 % at 1.5) and its first steps throw it off the walls"
        ),
        holds: Some(format!(
            "use h_over_spacing ≤ {BOUNDARY_MAX_H_OVER_SPACING} with \"dfsph\", or compliant walls"
        )),
    })
}

/// The least `α/Θ³` that [`sound_waves_damped`] asks of a WCSPH fluid,
/// `Θ` the Courant number of its signal speed at rest. The coarse dam break
/// of `tests/tests/stability_corners.rs`, probed at α = 0.01, 0.03, 0.1 and
/// 0.3 at the largest sound speed for 1 s, ran clean at `α/Θ³` ≥ 3.3 and its speeds grew
/// at 2.6 and below, past `10·sqrt(2gH)` within 0.1 s at 0.5 and below;
/// `haptic_wcsph` (α = 0.1, cfl = 0.3) is at 3.7.
pub(super) const SOUND_DAMPING: f64 = 3.5;

/// The largest `cfl` that [`sound_waves_damped`] admits at artificial
/// viscosity `alpha` wherever the signal criterion sets the step:
/// `(α/SOUND_DAMPING)^(1/3)`.
pub fn wcsph_largest_cfl(alpha: f64) -> f64 {
    (alpha / SOUND_DAMPING).cbrt()
}

/// WCSPH's sound waves damped at its step: `α ≥ SOUND_DAMPING·Θ³`, with
/// `Θ = c_s(1 + 0.6α)·dt/h` the Courant number of the signal speed of the
/// fluid at rest and `dt` its step there (the signal and viscous-diffusion
/// criteria of `sim::fluid::time_step`, at most `solver.dt_max`): `cfl`
/// itself wherever the signal criterion sets the step.
///
/// The leapfrog of `sim::fluid::wcsph` evaluates the forces with the
/// velocity and density predicted to the end of the step from the last
/// evaluation's rates, so for a sound wave of frequency `ω` (the kernel's
/// shortest have `ω ≈ c_s/h`) it is a predictor-corrector that amplifies
/// the wave at every step: in its linearisation by 0.9 % per step at
/// `ωdt = 0.4`, as `(ωdt)⁴` below. The artificial viscosity of eq. (7)
/// adds a drag `−g v` to the wave, `g ∝ α c_s/h`, and for `ωdt` 0.2-0.4
/// the linearisation is stable once `g ≥ 0.52-0.57 ω (ωdt)³` (a unit test
/// below): a least `α` growing as the cube
/// of the Courant number and independent of `c_s`, which only sets how
/// many steps, and so how much growth, a second of flow takes. Without `α`
/// no step is stable. The measured limit follows the Courant number of the
/// signal speed `c_s(1 + 0.6α)` (Monaghan's, which counts the viscous
/// term's own speed) at one `α/Θ³` from α = 0.01 to 0.3; on `c_s·dt/h`
/// alone it rose from 2.8-4 at α = 0.1 to 4.2-5.4 at α = 0.3.
pub(super) fn sound_waves_damped(p: &SphParameters, l: &Limits) -> Option<Breach> {
    let (rest, c, h) = (l.rest_step?, l.sound_speed?, l.h?);
    let alpha = f64::from(p.alpha);
    let dt = f64::from(rest.signal.min(rest.diffusion)).min(p.dt_max);
    let courant = c * (1.0 + 0.6 * alpha) * dt / h;
    let alpha_min = SOUND_DAMPING * courant.powi(3);
    if alpha >= alpha_min {
        return None;
    }
    let limit = format!(
        "the fluid at rest steps at the signal speed's Courant number c_s(1 + 0.6α)·dt/h = \
         {courant:.3}, where the leapfrog amplifies sound waves faster than α = {} of \
         eq. (7) damps them: that needs α ≥ {SOUND_DAMPING}·(c_s(1 + 0.6α)·dt/h)³ = {alpha_min:.4}",
        p.alpha
    );
    // Θ ≤ cfl (the step is at most the signal criterion's), so either holds.
    let alpha_enough = SOUND_DAMPING * f64::from(p.cfl).powi(3);
    Some(if alpha > 0.0 {
        Breach {
            key: "solver.cfl".into(),
            limit: format!("cfl = {}: {limit}", p.cfl),
            holds: Some(format!(
                "cfl ≤ (α/{SOUND_DAMPING})^(1/3) = {:.4} would hold (or solver.alpha ≥ \
                 {SOUND_DAMPING}·cfl³ = {alpha_enough:.4})",
                wcsph_largest_cfl(alpha)
            )),
        }
    } else {
        Breach {
            key: "solver.alpha".into(),
            limit: format!("α = 0 damps no sound wave at any step: {limit}"),
            holds: Some(format!(
                "α ≥ {SOUND_DAMPING}·cfl³ = {alpha_enough:.4} would hold at cfl = {}",
                p.cfl
            )),
        }
    })
}

#[cfg(test)]
mod tests {
    /// Growth per step of a sound wave `ρ' = −ω v`, `v' = ω ρ − g v` under
    /// the leapfrog of `sim::fluid::wcsph` at `θ = ωdt`: each step predicts
    /// the state the next evaluation is taken at from the last rates, and
    /// ends with the mean of the two. The spectral radius, by power
    /// iteration.
    fn growth_per_step(theta: f64, g_over_omega: f64) -> f64 {
        let mut state = [1.0, 0.3, 0.2, -0.1f64];
        let mut log_sum = 0.0;
        for i in 0..4000 {
            let [rho, v, rho_rate, a] = state;
            let (rho_p, v_p) = (rho + rho_rate * theta, v + a * theta);
            let (rho_rate_p, a_p) = (-v_p, rho_p - g_over_omega * v_p);
            state = [
                rho + 0.5 * (rho_rate + rho_rate_p) * theta,
                v + 0.5 * (a + a_p) * theta,
                rho_rate_p,
                a_p,
            ];
            let norm = state.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            state = state.map(|x| x / norm);
            if i >= 2000 {
                log_sum += norm.ln();
            }
        }
        (log_sum / 2000.0).exp()
    }

    /// The linearisation [`super::sound_waves_damped`] rests on: undamped,
    /// the wave grows at every step (0.9 % at `ωdt = 0.4`); for `ωdt` 0.2-0.4
    /// a drag of `0.5 ω (ωdt)³` does not hold it, `0.6 ω (ωdt)³` does.
    #[test]
    fn the_leapfrog_amplifies_sound_unless_damped_by_the_cube_of_the_step() {
        assert!((growth_per_step(0.4, 0.0) - 1.0089).abs() < 2e-4);
        for theta in [0.2, 0.3, 0.4] {
            assert!(growth_per_step(theta, 0.0) > 1.0, "θ = {theta}");
            assert!(
                growth_per_step(theta, 0.5 * theta.powi(3)) > 1.0,
                "θ = {theta}"
            );
            assert!(
                growth_per_step(theta, 0.6 * theta.powi(3)) < 1.0,
                "θ = {theta}"
            );
        }
    }

    /// `haptic_wcsph`'s text with `edits` applied, built: the error, if any.
    fn build_wcsph(edits: &[(&str, &str)]) -> Option<String> {
        let (_, text) = crate::scene::BUILTIN
            .iter()
            .find(|(name, _)| *name == "haptic_wcsph")
            .unwrap();
        let source = edits
            .iter()
            .fold(text.to_string(), |s, (from, to)| s.replace(from, to));
        let loaded = crate::scene::load_str(&source, "w.toml", &[]).unwrap();
        crate::scene::build(&loaded).err().map(|e| e.to_string())
    }

    /// WCSPH below its least damping is refused at its line (`cfl` on line
    /// 12 of `haptic_wcsph`, `alpha` on 11): above `cfl = (α/3.5)^(1/3)`,
    /// 0.3057 at its α = 0.1, naming `solver.cfl`; at α = 0 naming
    /// `solver.alpha`. The scene's own cfl = 0.3 and DFSPH at α = 0 build.
    #[test]
    fn wcsph_sound_waves_below_the_least_damping_are_refused_naming_the_key() {
        let e = build_wcsph(&[("cfl = 0.3", "cfl = 0.31")]).expect("refused");
        assert!(
            e.starts_with("w.toml:12:1: `solver.cfl`: cfl = 0.31: "),
            "{e}"
        );
        assert!(
            e.contains("Courant number c_s(1 + 0.6α)·dt/h = 0.310"),
            "{e}"
        );
        assert!(e.contains("cfl ≤ (α/3.5)^(1/3) = 0.3057 would hold"), "{e}");
        let e = build_wcsph(&[("alpha = 0.1", "alpha = 0.0")]).expect("refused");
        assert!(
            e.starts_with("w.toml:11:1: `solver.alpha`: α = 0 damps no sound wave"),
            "{e}"
        );
        assert!(
            e.contains("α ≥ 3.5·cfl³ = 0.0945 would hold at cfl = 0.3"),
            "{e}"
        );
        assert_eq!(build_wcsph(&[]), None);
        // At cfl = 0.4 the signal criterion's step is 8.2e-4 s (c_s = 6 m/s,
        // h = 1.3 cm); dt_max = 5e-4 s bounds it to Θ = 0.245, which holds.
        let cfl = ("cfl = 0.3", "cfl = 0.4");
        let e = build_wcsph(&[cfl]).expect("refused");
        assert!(e.contains("`solver.cfl`"), "{e}");
        assert_eq!(
            build_wcsph(&[cfl, ("dt_max = 1.0e-3", "dt_max = 5.0e-4")]),
            None
        );
        let set = ["solver.alpha=0".to_string(), "solver.cfl=1".to_string()];
        let loaded = crate::scene::builtin("haptic_default", &set).unwrap();
        assert!(crate::scene::build(&loaded).is_ok());
    }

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
