//! Tait equation of state for weakly compressible water, eq. (8), and the
//! sound-speed rule under eq. (9).

use super::Real;
use serde::Deserialize;

/// `p = B ((ρ/ρ0)^γ − 1)`, eq. (8); atmospheric pressure neglected.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tait {
    /// Reference density `ρ0` (kg/m³).
    pub rho0: Real,
    /// Stiffness `B` (Pa).
    pub b: Real,
    /// Exponent `γ` (7 for water).
    pub gamma: Real,
}

/// How `B` is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SoundSpeed {
    /// The rule under eq. (9): `c_s = 10 v_max`, `v_max² = 2 g H` with `H`
    /// the fluid height, hence `B = ρ0 c_s² / γ` and `|δρ|/ρ ≈ 0.01`.
    Rule,
    /// A given sound speed `c_s` at rest (m/s).
    Value(Real),
}

impl Tait {
    /// `B` from the rule under eq. (9): `c_s = 10·sqrt(2 g H)`.
    pub fn from_rule(rho0: Real, gamma: Real, gravity: Real, height: Real) -> Self {
        let c = 10.0 * (2.0 * gravity.abs() * height).sqrt();
        Self::from_sound_speed(rho0, gamma, c)
    }

    /// `B = ρ0 c_s² / γ` for a sound speed `c_s` at rest (m/s).
    pub fn from_sound_speed(rho0: Real, gamma: Real, c: Real) -> Self {
        Self {
            rho0,
            b: rho0 * c * c / gamma,
            gamma,
        }
    }

    /// Pressure at density `rho`, eq. (8) (Pa).
    #[inline]
    pub fn pressure(&self, rho: Real) -> Real {
        self.b * (self.ratio_pow_gamma(rho) - 1.0)
    }

    /// `(ρ/ρ0)^γ`, with a fast path for the integer exponent of water.
    #[inline]
    fn ratio_pow_gamma(&self, rho: Real) -> Real {
        let r = rho / self.rho0;
        if self.gamma == 7.0 {
            let r2 = r * r;
            r2 * r2 * r2 * r
        } else {
            r.powf(self.gamma)
        }
    }

    /// Sound speed at rest `c0 = sqrt(γ B / ρ0)` (m/s).
    pub fn sound_speed_at_rest(&self) -> Real {
        (self.gamma * self.b / self.rho0).sqrt()
    }

    /// Local sound speed `c = sqrt(dp/dρ) = c0 (ρ/ρ0)^((γ−1)/2)` (m/s),
    /// used for `c̄_ij` of eq. (7) and the time step.
    #[inline]
    pub fn sound_speed(&self, rho: Real) -> Real {
        let c2 = self.gamma * self.b / self.rho0 * self.ratio_pow_gamma(rho) * self.rho0 / rho;
        c2.max(0.0).sqrt()
    }

    /// Internal energy per unit mass at density `rho` (J/kg): the work of
    /// compression under eq. (8),
    /// `e = ∫_{ρ0}^{ρ} p/ρ'² dρ' = B[(ρ^{γ−1} − ρ0^{γ−1})/((γ−1)ρ0^γ) + 1/ρ − 1/ρ0]`,
    /// zero at `ρ0` and positive elsewhere: the energy the fluid's pressure
    /// stores, which with the kinetic and potential energy the
    /// semi-discrete SPH of eqs. (4)-(5) conserves.
    pub fn internal_energy(&self, rho: Real) -> f64 {
        let (b, g, r0, r) = (
            f64::from(self.b),
            f64::from(self.gamma),
            f64::from(self.rho0),
            f64::from(rho),
        );
        b * ((r.powf(g - 1.0) - r0.powf(g - 1.0)) / ((g - 1.0) * r0.powf(g)) + 1.0 / r - 1.0 / r0)
    }

    /// The density at which eq. (8) gives pressure `p` (inverse of eq. 8),
    /// used to start a column in hydrostatic equilibrium.
    pub fn density_at_pressure(&self, p: Real) -> Real {
        self.rho0 * (1.0 + p / self.b).powf(1.0 / self.gamma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rule_gives_ten_times_the_free_fall_speed() {
        let eos = Tait::from_rule(1000.0, 7.0, 9.81, 0.6);
        let v = (2.0f32 * 9.81 * 0.6).sqrt();
        assert!((eos.sound_speed_at_rest() - 10.0 * v).abs() < 1e-3 * v);
        // eq. (9): relative density variation ~ (v/c)^2 = 0.01 at p = rho0 v^2.
        let rho = eos.density_at_pressure(1000.0 * v * v);
        assert!(((rho - 1000.0) / 1000.0 - 0.01).abs() < 0.002);
    }

    #[test]
    fn pressure_inverts_and_sound_speed_is_dp_drho() {
        let eos = Tait::from_sound_speed(1000.0, 7.0, 30.0);
        for p in [0.0f32, 500.0, 5000.0, -200.0] {
            let rho = eos.density_at_pressure(p);
            assert!((eos.pressure(rho) - p).abs() < 0.5);
        }
        let rho = 1003.0f32;
        let d = 0.01f32;
        let dp = (eos.pressure(rho + d) - eos.pressure(rho - d)) / (2.0 * d);
        assert!((dp.sqrt() - eos.sound_speed(rho)).abs() < 0.05);
    }
}
