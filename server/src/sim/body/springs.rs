//! Mass-spring-dashpot network (paper section 3.1): linear springs with a
//! dashpot along each, between point masses, and the explicit stability
//! bound of semi-implicit Euler for it.

use crate::sim::Vec3;

/// One spring-dashpot between vertices `a` and `b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spring {
    /// First vertex.
    pub a: u32,
    /// Second vertex.
    pub b: u32,
    /// Length at which the spring exerts no force (m).
    pub rest_length: f32,
    /// Stiffness k (N/m).
    pub stiffness: f32,
    /// Dashpot coefficient b along the spring (N·s/m).
    pub damping: f32,
}

/// A set of springs over externally stored positions, velocities and masses.
#[derive(Clone, Debug, Default)]
pub struct SpringNetwork {
    springs: Vec<Spring>,
}

impl SpringNetwork {
    /// An empty network.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one spring with stiffness `k` and damping `b` on every edge,
    /// its rest length the edge's length in `rest_positions`.
    pub fn add_edges(&mut self, edges: &[[u32; 2]], rest_positions: &[Vec3], k: f32, b: f32) {
        self.springs.extend(edges.iter().map(|&[a, b_]| Spring {
            a,
            b: b_,
            rest_length: (rest_positions[b_ as usize] - rest_positions[a as usize]).norm(),
            stiffness: k,
            damping: b,
        }));
    }

    /// Replaces every spring's rest length by `rest(index, spring)`, stopping
    /// at the first error.
    pub fn try_set_rest_lengths<E>(
        &mut self,
        mut rest: impl FnMut(usize, &Spring) -> Result<f32, E>,
    ) -> Result<(), E> {
        for (index, s) in self.springs.iter_mut().enumerate() {
            s.rest_length = rest(index, s)?;
        }
        Ok(())
    }

    /// The springs.
    pub fn springs(&self) -> &[Spring] {
        &self.springs
    }

    /// Adds every spring's force to `forces`: on `a`,
    /// `f = [k (|d| − L₀) + b (v_b − v_a)·u] u` with `d = x_b − x_a`, `u = d/|d|`,
    /// and `−f` on `b`, so the network's forces sum to zero exactly.
    pub fn accumulate_forces(&self, positions: &[Vec3], velocities: &[Vec3], forces: &mut [Vec3]) {
        for s in &self.springs {
            let (a, b) = (s.a as usize, s.b as usize);
            let d = positions[b] - positions[a];
            let length = d.norm();
            if length <= f32::MIN_POSITIVE {
                continue;
            }
            let u = d / length;
            let stretch_rate = (velocities[b] - velocities[a]).dot(&u);
            let f = (s.stiffness * (length - s.rest_length) + s.damping * stretch_rate) * u;
            forces[a] += f;
            forces[b] -= f;
        }
    }

    /// Elastic energy `Σ ½ k (|d| − L₀)²` (J).
    pub fn potential_energy(&self, positions: &[Vec3]) -> f64 {
        self.springs
            .iter()
            .map(|s| {
                let length = (positions[s.b as usize] - positions[s.a as usize]).norm() as f64;
                0.5 * s.stiffness as f64 * (length - s.rest_length as f64).powi(2)
            })
            .sum()
    }

    /// Adds each spring's share of the Gershgorin row sums of the
    /// mass-normalised stiffness and damping matrices `M^{-½} K M^{-½}`,
    /// `M^{-½} B M^{-½}`: for vertex `i` and a spring to `j`,
    /// `κ (1/m_i + 1/√(m_i m_j))`. The stiffness κ of a spring's 3×3 block is
    /// the larger of its axial `k` and its geometric (tension) stiffness
    /// `|T|/|d| = k |1 − L₀/|d||`; the damping block is `b u uᵀ`.
    /// The largest row sum bounds the squared highest eigenfrequency.
    pub fn accumulate_row_bounds(
        &self,
        positions: &[Vec3],
        masses: &[f32],
        stiffness_rows: &mut [f64],
        damping_rows: &mut [f64],
    ) {
        for s in &self.springs {
            let (a, b) = (s.a as usize, s.b as usize);
            let length = (positions[b] - positions[a]).norm() as f64;
            let k = s.stiffness as f64;
            let geometric = if length > 0.0 {
                k * (1.0 - s.rest_length as f64 / length).abs()
            } else {
                k
            };
            let kappa = k.max(geometric);
            let (ma, mb) = (masses[a] as f64, masses[b] as f64);
            let cross = 1.0 / (ma * mb).sqrt();
            stiffness_rows[a] += kappa * (1.0 / ma + cross);
            stiffness_rows[b] += kappa * (1.0 / mb + cross);
            damping_rows[a] += s.damping as f64 * (1.0 / ma + cross);
            damping_rows[b] += s.damping as f64 * (1.0 / mb + cross);
        }
    }
}

/// Largest stable step of semi-implicit (symplectic) Euler for
/// `ẍ = −λ_K x − λ_B ẋ` (s): `h < 4 / (λ_B + √(λ_B² + 4 λ_K))`, i.e.
/// `h < (2/ω)(√(1+ζ²) − ζ)` with `ω² = λ_K`, `2ζω = λ_B`; `2/ω = 2√(m/k)`
/// without damping. Applied to a network with the bounds `λ_K`, `λ_B` of the
/// highest mode, it is exact when damping is proportional to stiffness (one
/// set of modes) and a heuristic otherwise. Infinite when both are zero.
pub fn critical_step(stiffness_bound: f64, damping_bound: f64) -> f64 {
    let denominator =
        damping_bound + (damping_bound * damping_bound + 4.0 * stiffness_bound).sqrt();
    if denominator > 0.0 {
        4.0 / denominator
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two masses on one spring along x, stretched by `stretch`.
    fn pair(k: f32, b: f32, masses: [f32; 2], stretch: f32) -> (SpringNetwork, Vec<Vec3>) {
        let rest = vec![Vec3::zeros(), Vec3::new(0.1, 0.0, 0.0)];
        let mut network = SpringNetwork::new();
        network.add_edges(&[[0, 1]], &rest, k, b);
        let total = masses[0] + masses[1];
        // Stretch about the centre of mass so it stays at rest.
        let x = vec![
            rest[0] - Vec3::new(stretch * masses[1] / total, 0.0, 0.0),
            rest[1] + Vec3::new(stretch * masses[0] / total, 0.0, 0.0),
        ];
        (network, x)
    }

    /// Runs symplectic Euler, returning the separation minus rest length after every step.
    fn run(
        network: &SpringNetwork,
        mut x: Vec<Vec3>,
        masses: [f32; 2],
        h: f32,
        steps: usize,
    ) -> Vec<f32> {
        let mut v = vec![Vec3::zeros(); 2];
        let mut out = Vec::with_capacity(steps);
        for _ in 0..steps {
            let mut f = vec![Vec3::zeros(); 2];
            network.accumulate_forces(&x, &v, &mut f);
            for i in 0..2 {
                v[i] += h * f[i] / masses[i];
                x[i] += h * v[i];
            }
            out.push((x[1] - x[0]).norm() - 0.1);
        }
        out
    }

    #[test]
    fn spring_frequency_matches_sqrt_k_over_mu() {
        let (k, masses) = (400.0f32, [0.02f32, 0.06]);
        let mu = masses[0] * masses[1] / (masses[0] + masses[1]);
        let omega = (k / mu).sqrt() as f64;
        let (network, x) = pair(k, 0.0, masses, 0.01);
        let h = 1e-5f32;
        let steps = (6.0 * std::f64::consts::TAU / omega / h as f64) as usize;
        let s = run(&network, x, masses, h, steps);
        // Upward zero crossings of the stretch, interpolated.
        let crossings: Vec<f64> = s
            .windows(2)
            .enumerate()
            .filter(|(_, w)| w[0] < 0.0 && w[1] >= 0.0)
            .map(|(i, w)| (i as f64 + (w[0] / (w[0] - w[1])) as f64 + 1.0) * h as f64)
            .collect();
        assert!(crossings.len() >= 5);
        let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
        let measured = std::f64::consts::TAU / period;
        assert!(
            (measured / omega - 1.0).abs() < 0.02,
            "{measured} vs {omega}"
        );
    }

    #[test]
    fn damped_spring_decays_at_exp_minus_b_t_over_two_mu() {
        let (k, b, masses) = (400.0f32, 0.4f32, [0.02f32, 0.06]);
        let mu = (masses[0] * masses[1] / (masses[0] + masses[1])) as f64;
        let (network, x) = pair(k, b, masses, 0.01);
        let h = 1e-5f32;
        let steps = 20_000;
        let s = run(&network, x, masses, h, steps);
        // Peak amplitudes early and late; their ratio is the envelope decay.
        let peak = |range: std::ops::Range<usize>| {
            s[range.clone()]
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                .map(|(i, v)| ((range.start + i) as f64 * h as f64, v.abs() as f64))
                .unwrap()
        };
        let period_steps = (std::f64::consts::TAU * (mu / k as f64).sqrt() / h as f64) as usize + 1;
        let (t0, a0) = peak(0..period_steps);
        let (t1, a1) = peak(steps - period_steps..steps);
        let measured = (a0 / a1).ln() / (t1 - t0);
        let expected = b as f64 / (2.0 * mu);
        assert!(
            (measured / expected - 1.0).abs() < 0.03,
            "{measured} vs {expected}"
        );
    }

    #[test]
    fn network_forces_sum_to_zero() {
        let rest: Vec<Vec3> = (0..4)
            .map(|i| Vec3::new(i as f32, (i * i) as f32, 0.5))
            .collect();
        let mut network = SpringNetwork::new();
        network.add_edges(&[[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]], &rest, 50.0, 0.3);
        let x: Vec<Vec3> = rest
            .iter()
            .enumerate()
            .map(|(i, p)| p * (1.0 + 0.1 * i as f32))
            .collect();
        let v: Vec<Vec3> = (0..4)
            .map(|i| Vec3::new(0.0, i as f32, -(i as f32)))
            .collect();
        let mut f = vec![Vec3::zeros(); 4];
        network.accumulate_forces(&x, &v, &mut f);
        let total: Vec3 = f.iter().sum();
        assert!(total.norm() < 1e-4 * f.iter().map(|f| f.norm()).sum::<f32>());
    }

    #[test]
    fn row_bound_of_two_masses_is_k_over_mu() {
        let (k, masses) = (400.0f32, [0.02f32, 0.02]);
        let (network, x) = pair(k, 0.0, masses, 0.0);
        let (mut rk, mut rb) = (vec![0.0; 2], vec![0.0; 2]);
        network.accumulate_row_bounds(&x, &masses, &mut rk, &mut rb);
        let mu = 0.01f64;
        assert!((rk[0] / (k as f64 / mu) - 1.0).abs() < 1e-6);
        assert_eq!(rb, vec![0.0; 2]);
    }

    #[test]
    fn critical_step_is_two_over_omega_undamped() {
        assert!((critical_step(100.0, 0.0) - 0.2).abs() < 1e-12);
        assert!((critical_step(0.0, 10.0) - 0.2).abs() < 1e-12);
        assert_eq!(critical_step(0.0, 0.0), f64::INFINITY);
    }
}
