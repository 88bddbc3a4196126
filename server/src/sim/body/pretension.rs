//! Spring tensions that hold given vertex loads in static equilibrium, used
//! to pre-stress a body so that its initial shape is at rest under its gas
//! overpressure.

use super::springs::Spring;
use crate::sim::Vec3;

/// Result of [`balancing_tensions`].
#[derive(Clone, Debug, PartialEq)]
pub struct Tensions {
    /// Tension of each spring (N), positive when pulling its ends together.
    pub tensions: Vec<f64>,
    /// Remaining out-of-balance force `|Σ_e T_e u_e + F|` over `|F|` (2-norms
    /// over all vertices); near zero when the springs can carry the loads.
    pub relative_residual: f64,
}

/// Least-squares spring tensions `T` with `Σ_{e∋i} ±T_e u_e = −F_i` at
/// every vertex (`u_e` the unit vector from `a` to `b`, `+` at `a`), by
/// conjugate gradients on the normal equations (CGLS). A closed,
/// triangulated convex surface is statically determinate (3V − 6 springs for
/// 3V equations less the six rigid motions), so pressure loads, which have no
/// net force or torque, are balanced exactly; with fewer springs the
/// residual is what they cannot carry.
pub fn balancing_tensions(springs: &[Spring], positions: &[Vec3], loads: &[Vec3]) -> Tensions {
    let directions: Vec<[f64; 3]> = springs
        .iter()
        .map(|s| {
            let d = (positions[s.b as usize] - positions[s.a as usize]).cast::<f64>();
            let n = d.norm();
            if n > 0.0 { (d / n).into() } else { [0.0; 3] }
        })
        .collect();
    // A t: net spring force on each vertex; Aᵀ y: each spring's stretch of y.
    let apply = |t: &[f64], out: &mut [[f64; 3]]| {
        out.fill([0.0; 3]);
        for ((s, u), &te) in springs.iter().zip(&directions).zip(t) {
            for k in 0..3 {
                out[s.a as usize][k] += te * u[k];
                out[s.b as usize][k] -= te * u[k];
            }
        }
    };
    let apply_transpose = |y: &[[f64; 3]], out: &mut [f64]| {
        for ((s, u), o) in springs.iter().zip(&directions).zip(out.iter_mut()) {
            let (ya, yb) = (y[s.a as usize], y[s.b as usize]);
            *o = (0..3).map(|k| (ya[k] - yb[k]) * u[k]).sum();
        }
    };
    let dot3 = |a: &[[f64; 3]], b: &[[f64; 3]]| -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| x[0] * y[0] + x[1] * y[1] + x[2] * y[2])
            .sum()
    };
    let dot = |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(x, y)| x * y).sum() };

    let n = positions.len();
    let mut r: Vec<[f64; 3]> = loads
        .iter()
        .map(|f| [-f.x as f64, -f.y as f64, -f.z as f64])
        .collect();
    let load_norm = dot3(&r, &r).sqrt();
    let mut t = vec![0.0; springs.len()];
    let mut s = vec![0.0; springs.len()];
    apply_transpose(&r, &mut s);
    let mut p = s.clone();
    let mut q = vec![[0.0; 3]; n];
    let mut gamma = dot(&s, &s);
    let gamma0 = gamma;
    for _ in 0..(10 * springs.len()).max(100) {
        if gamma <= 1e-24 * gamma0 || gamma == 0.0 {
            break;
        }
        apply(&p, &mut q);
        let qq = dot3(&q, &q);
        if qq == 0.0 {
            break;
        }
        let alpha = gamma / qq;
        for (te, pe) in t.iter_mut().zip(&p) {
            *te += alpha * pe;
        }
        for (ri, qi) in r.iter_mut().zip(&q) {
            for k in 0..3 {
                ri[k] -= alpha * qi[k];
            }
        }
        apply_transpose(&r, &mut s);
        let next = dot(&s, &s);
        let beta = next / gamma;
        gamma = next;
        for (pe, se) in p.iter_mut().zip(&s) {
            *pe = se + beta * *pe;
        }
    }
    Tensions {
        tensions: t,
        relative_residual: if load_norm > 0.0 {
            dot3(&r, &r).sqrt() / load_norm
        } else {
            0.0
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tetrahedron_under_pressure_is_balanced_exactly() {
        // Regular tetrahedron: 4 vertices, 6 springs = 3V − 6, statically determinate.
        let x = [
            Vec3::new(1.0, 1.0, 1.0),
            Vec3::new(1.0, -1.0, -1.0),
            Vec3::new(-1.0, 1.0, -1.0),
            Vec3::new(-1.0, -1.0, 1.0),
        ];
        let mut springs = Vec::new();
        for a in 0..4u32 {
            for b in a + 1..4 {
                springs.push(Spring {
                    a,
                    b,
                    rest_length: 1.0,
                    stiffness: 1.0,
                    damping: 0.0,
                });
            }
        }
        // Outward loads along each vertex's position, as a pressure would give.
        let loads: Vec<Vec3> = x.iter().map(|p| 3.0 * p).collect();
        let solved = balancing_tensions(&springs, &x, &loads);
        assert!(
            solved.relative_residual < 1e-9,
            "{}",
            solved.relative_residual
        );
        // By symmetry the six tensions are equal; at (1,1,1) each edge makes
        // u·x̂ = −2/√6 with the load 3√3, so 3 T 2/√6 = 3√3 and T = 3/√2.
        let expected = 3.0 / 2f64.sqrt();
        assert!(
            solved
                .tensions
                .iter()
                .all(|t| (t - expected).abs() < 1e-6 * expected)
        );
    }
}
