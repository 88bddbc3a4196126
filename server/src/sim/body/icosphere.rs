//! Icosphere triangulation of the unit sphere: a regular icosahedron whose
//! triangles are split into four, `subdivision` times, with every new vertex
//! projected back onto the sphere. Its topological dual is the simplex-mesh
//! sphere of section 3.1 (Flores and de la Fraga, 2004).

use std::collections::HashMap;

/// A closed triangle mesh of the unit sphere centred at the origin.
/// Triangles are counter-clockwise seen from outside (outward normals).
#[derive(Clone, Debug)]
pub struct Icosphere {
    /// Vertex positions, all at distance 1 from the origin: `10·4^k + 2` of them.
    pub positions: Vec<[f32; 3]>,
    /// Triangles as vertex indices, outward counter-clockwise: `20·4^k` of them.
    pub triangles: Vec<[u32; 3]>,
}

/// Builds the icosphere at the given subdivision level `k`
/// (`20·4^k` triangles, `10·4^k + 2` vertices).
pub fn icosphere(subdivision: u32) -> Icosphere {
    let t = (1.0 + 5.0_f64.sqrt()) / 2.0;
    let mut positions: Vec<[f64; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| normalised(*p))
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivision {
        let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<[f64; 3]>| -> u32 {
            let key = (a.min(b), a.max(b));
            *midpoints.entry(key).or_insert_with(|| {
                let (pa, pb) = (positions[a as usize], positions[b as usize]);
                positions.push(normalised([pa[0] + pb[0], pa[1] + pb[1], pa[2] + pb[2]]));
                (positions.len() - 1) as u32
            })
        };
        let mut finer = Vec::with_capacity(triangles.len() * 4);
        for &[a, b, c] in &triangles {
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            finer.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = finer;
    }
    Icosphere {
        positions: positions
            .iter()
            .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
            .collect(),
        triangles,
    }
}

fn normalised(p: [f64; 3]) -> [f64; 3] {
    let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    [p[0] / n, p[1] / n, p[2] / n]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn icosphere_counts_match_20_times_4_to_the_k() {
        for k in 0..=4 {
            let s = icosphere(k);
            assert_eq!(s.triangles.len(), 20 * 4usize.pow(k));
            assert_eq!(s.positions.len(), 10 * 4usize.pow(k) + 2);
        }
    }

    #[test]
    fn icosphere_triangles_face_outward() {
        let s = icosphere(2);
        for t in &s.triangles {
            let [a, b, c] = t.map(|i| s.positions[i as usize]);
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let n = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let centre = [a[0] + b[0] + c[0], a[1] + b[1] + c[1], a[2] + b[2] + c[2]];
            assert!(n[0] * centre[0] + n[1] * centre[1] + n[2] * centre[2] > 0.0);
        }
    }
}
