//! Enclosed gas that keeps a closed body inflated: isothermal ideal gas,
//! `P V = P₀ V₀`, inside an ambient pressure `P_a`. The net outward (gauge)
//! pressure on the surface is `p(V) = P₀ V₀/V − P_a`; at rest it is the
//! overpressure `P₀ − P_a`, held by the membrane's tension. The gas bulk
//! modulus at rest is `P₀`.

/// Isothermal gas filling a body of rest volume `V₀` at absolute pressure `P₀`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnclosedGas {
    /// Absolute gas pressure at the rest volume, `P₀` (Pa), also the gas
    /// bulk modulus there. Zero (with zero ambient) disables the gas.
    pub rest_pressure: f64,
    /// Absolute pressure outside the body, `P_a` (Pa).
    pub ambient_pressure: f64,
    /// Enclosed volume of the rest shape, `V₀` (m³).
    pub rest_volume: f64,
}

impl EnclosedGas {
    /// Net outward pressure on the surface, `P₀ V₀/V − P_a` (Pa). A collapsed
    /// or inverted volume (V ≤ 0) is clamped to a tiny positive volume so the
    /// gas pushes the surface back out.
    pub fn net_pressure(&self, volume: f64) -> f64 {
        self.rest_pressure * self.rest_volume / self.clamped(volume) - self.ambient_pressure
    }

    /// `|dp/dV| = P₀ V₀ / V²` (Pa/m³), the gas's stiffness against volume change.
    pub fn pressure_slope(&self, volume: f64) -> f64 {
        self.rest_pressure * self.rest_volume / self.clamped(volume).powi(2)
    }

    /// Work needed to bring the gas from `V₀` to `V` against `p(V)` (J):
    /// `−∫ p dV = P_a (V − V₀) − P₀ V₀ ln(V/V₀)`, zero at rest.
    pub fn potential_energy(&self, volume: f64) -> f64 {
        let v = self.clamped(volume);
        self.ambient_pressure * (v - self.rest_volume)
            - self.rest_pressure * self.rest_volume * (v / self.rest_volume).ln()
    }

    fn clamped(&self, volume: f64) -> f64 {
        volume.max(1e-6 * self.rest_volume)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn net_pressure_follows_boyle_law() {
        let gas = EnclosedGas {
            rest_pressure: 1e5,
            ambient_pressure: 1e5,
            rest_volume: 2.0,
        };
        assert_eq!(gas.net_pressure(2.0), 0.0);
        // Absolute pressure times volume is constant.
        for v in [0.5, 1.0, 3.0] {
            assert!(((gas.net_pressure(v) + 1e5) * v - 2e5).abs() < 1e-6);
        }
    }

    #[test]
    fn potential_energy_derivative_is_minus_pressure() {
        let gas = EnclosedGas {
            rest_pressure: 1.2e5,
            ambient_pressure: 1e5,
            rest_volume: 2.0,
        };
        let (v, dv) = (1.5, 1e-6);
        let derivative = (gas.potential_energy(v + dv) - gas.potential_energy(v - dv)) / (2.0 * dv);
        assert!((derivative + gas.net_pressure(v)).abs() < 1e-3);
        assert_eq!(gas.potential_energy(2.0), 0.0);
    }
}
