//! The adaptive time step of the WCSPH leapfrog: one limit per term it
//! integrates, from the state of the last force evaluation.
//!
//! * **Force**: `dt_f = cfl·sqrt(h/max_i|a_i|)` (Monaghan 1994, as SPHysics
//!   uses it), `a` the total acceleration, external forces included.
//! * **Signal**: `dt_cv = cfl·h/s` with the signal speed
//!   `s = c + max(μ, 0.6(α c + β μ))`, `c = max_i c_i` (eq. 8) and
//!   `μ = max|μ_ij|` of eq. (7) over approaching pairs. `c + μ` is
//!   SPHysics' criterion (sound carried at the compression speed);
//!   `c + 0.6(α c + β μ)` is Monaghan's (1992, *Annu. Rev. Astron.
//!   Astrophys.* 30; 2005, *Rep. Prog. Phys.* 68),
//!   which counts both terms of the artificial viscosity of eq. (7): without
//!   them a scene at `α = β = 10` was stepped at `cfl·h/c` and reached
//!   10⁶ m/s within 13 ms.
//! * **Viscous diffusion**: the artificial viscosity of eq. (7) is, for
//!   the cubic spline, a shear viscosity `ν = (α c + β μ) h / (2(D + 2))`
//!   (Monaghan 2005; `β μ` plays the role of `α c` in its
//!   quadratic term), and an explicit step of a diffusion is stable for
//!   `dt_ν = 0.125 h²/ν` (Morris, Fox and Zhu 1997), so
//!   `dt_ν = (D + 2) h / (4(α c + β μ))`. It binds for `cfl > 0.6` at large
//!   `α` or `β`; it already carries its safety factor, so `cfl` does not
//!   scale it.
//! * **Advection**: `dt_v = cfl·0.4·Δx/max_i|v_i|` (DFSPH's step,
//!   SPlisHSPlasH's rule): no particle moves more than `0.4·cfl` spacings
//!   in a step, so none passes through the repulsion range of a boundary
//!   particle (`3Δx/4`) or the contact distance of a wall (`Δx/2`) in one
//!   step. The signal criterion implies it while `c` exceeds about
//!   `2.5 (h/Δx) v`, as at the rule `c_s = 10·sqrt(2gH)` under eq. (9); it
//!   binds when a scene sets `solver.sound_speed` near the flow speed,
//!   where without it a dam break at `c_s = 1.01·sqrt(2gH)`, `cfl = 0.7`
//!   moved particles most of a spacing per step into the walls'
//!   repulsion and reached 10³ m/s within 12 steps.

use super::interaction::InteractionStats;
use crate::sim::Real;

/// The limits of one step (s), each as defined in the module docs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepLimits {
    /// Force criterion `cfl·sqrt(h/|a|max)`, infinite without acceleration.
    pub force: Real,
    /// Signal criterion `cfl·h/(c + max(μ, 0.6(α c + β μ)))`.
    pub signal: Real,
    /// Viscous-diffusion criterion `(D + 2) h / (4(α c + β μ))`, infinite
    /// without viscosity.
    pub diffusion: Real,
    /// Advection criterion `cfl·0.4·Δx/|v|max`, infinite at rest.
    pub advection: Real,
}

/// What the step limits depend on besides the last evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInputs {
    /// Smoothing length `h` (m).
    pub h: Real,
    /// Initial particle spacing `Δx` (m).
    pub spacing: Real,
    /// Courant number.
    pub cfl: Real,
    /// `α` of eq. (7).
    pub alpha: Real,
    /// `β` of eq. (7).
    pub beta: Real,
    /// Sound speed at rest `c_s` (m/s): the signal speed is never taken
    /// below it.
    pub sound_speed_at_rest: Real,
}

impl StepLimits {
    /// The limits of a `D`-dimensional fluid whose largest acceleration
    /// and speed are `a_max` (m/s²) and `v_max` (m/s), with the sound and
    /// approach speeds of `stats`.
    pub fn new<const D: usize>(
        inputs: &StepInputs,
        stats: &InteractionStats,
        a_max: Real,
        v_max: Real,
    ) -> Self {
        let StepInputs {
            h,
            spacing,
            cfl,
            alpha,
            beta,
            sound_speed_at_rest,
        } = *inputs;
        let c = stats.max_sound_speed.max(sound_speed_at_rest);
        let mu = stats.max_approach_speed;
        let viscous = alpha * c + beta * mu;
        let force = if a_max > 0.0 {
            cfl * (h / a_max).sqrt()
        } else {
            Real::INFINITY
        };
        let signal = cfl * h / (c + mu.max(0.6 * viscous));
        let diffusion = if viscous > 0.0 {
            (D as Real + 2.0) * h / (4.0 * viscous)
        } else {
            Real::INFINITY
        };
        let advection = if v_max > 0.0 {
            cfl * 0.4 * spacing / v_max
        } else {
            Real::INFINITY
        };
        Self {
            force,
            signal,
            diffusion,
            advection,
        }
    }

    /// The step: the smallest of the limits (s).
    pub fn dt(&self) -> Real {
        self.force
            .min(self.signal)
            .min(self.diffusion)
            .min(self.advection)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const INPUTS: StepInputs = StepInputs {
        h: 0.01,
        spacing: 0.008,
        cfl: 0.4,
        alpha: 0.0,
        beta: 0.0,
        sound_speed_at_rest: 20.0,
    };

    fn stats(c: Real, mu: Real) -> InteractionStats {
        InteractionStats {
            max_sound_speed: c,
            max_approach_speed: mu,
        }
    }

    #[test]
    fn without_viscosity_the_signal_is_sphysics_sound_plus_approach_speed() {
        let l = StepLimits::new::<2>(&INPUTS, &stats(25.0, 5.0), 0.0, 0.0);
        assert_eq!(l.force, Real::INFINITY);
        assert_eq!(l.diffusion, Real::INFINITY);
        assert_eq!(l.advection, Real::INFINITY);
        assert!((l.signal - 0.4 * 0.01 / 30.0).abs() < 1e-9, "{l:?}");
        // Never below the sound speed at rest.
        let l = StepLimits::new::<2>(&INPUTS, &stats(0.0, 0.0), 400.0, 0.0);
        assert!((l.signal - 0.4 * 0.01 / 20.0).abs() < 1e-9, "{l:?}");
        assert!((l.force - 0.4 * (0.01 / 400.0 as Real).sqrt()).abs() < 1e-9);
        assert_eq!(l.dt(), l.signal.min(l.force));
    }

    #[test]
    fn alpha_and_beta_enter_the_signal_speed_as_in_monaghan_1992() {
        let inputs = StepInputs {
            alpha: 10.0,
            beta: 10.0,
            ..INPUTS
        };
        // s = 20 + 0.6·(10·20 + 10·5) = 170 m/s, against 25 m/s without them.
        let l = StepLimits::new::<2>(&inputs, &stats(20.0, 5.0), 0.0, 0.0);
        assert!((l.signal - 0.4 * 0.01 / 170.0).abs() < 1e-9, "{l:?}");
        // ν = 250·0.01/8 m²/s: dt_ν = 0.125 h²/ν = 4·0.01/(4·250).
        assert!((l.diffusion - 0.01 / 250.0).abs() < 1e-9, "{l:?}");
        // 3D: ν = 250·0.01/10, dt_ν = 5·0.01/(4·250).
        let l3 = StepLimits::new::<3>(&inputs, &stats(20.0, 5.0), 0.0, 0.0);
        assert!((l3.diffusion - 5.0 * 0.01 / 1000.0).abs() < 1e-9, "{l3:?}");
        // At cfl = 1 the diffusion bound is the smaller one.
        let l = StepLimits::new::<2>(
            &StepInputs { cfl: 1.0, ..inputs },
            &stats(20.0, 5.0),
            0.0,
            0.0,
        );
        assert!(l.diffusion < l.signal && l.dt() == l.diffusion, "{l:?}");
    }

    #[test]
    fn a_flow_near_the_sound_speed_is_bounded_by_advection() {
        // c = 2 m/s, v = 1.8 m/s: the signal criterion lets a particle move
        // 0.4·0.01·1.8/3.8 = 1.9 mm = 0.24 Δx per step, the advection one
        // 0.4·0.4 = 0.16 Δx.
        let slow = StepInputs {
            sound_speed_at_rest: 2.0,
            ..INPUTS
        };
        let l = StepLimits::new::<2>(&slow, &stats(2.0, 1.8), 0.0, 1.8);
        assert!(
            (l.advection - 0.4 * 0.4 * 0.008 / 1.8).abs() < 1e-9,
            "{l:?}"
        );
        assert_eq!(l.dt(), l.advection);
        // At ten times the flow speed the signal criterion binds.
        let l = StepLimits::new::<2>(&slow, &stats(18.0, 1.8), 0.0, 1.8);
        assert_eq!(l.dt(), l.signal);
    }
}
