//! Uniform neighbour grid of cell size equal to the kernel support `2h`
//! (paper section 4: "a grid of cubes of size 2h"), rebuilt every step by a
//! counting sort in O(n). Unlike the paper's per-cell lists, particles are
//! reordered by cell so that a cell's particles are contiguous in memory.
//!
//! Particles outside the grid are clamped into its border cells, which keeps
//! every pair closer than the support in the same or adjacent cells (clamping
//! is monotone), so the search stays exact, only slower, for strays. Periodic
//! axes wrap: their cells tile the period exactly and neighbour cells across
//! the seam come with the shift that brings their particles next to ours.

use super::{Real, VecD};
use rayon::prelude::*;

/// Geometry of the grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSpec<const D: usize> {
    /// Lower corner of cell (0, …, 0) (m).
    pub origin: VecD<D>,
    /// Cell edge per axis (m), at least the kernel support.
    pub cell_size: VecD<D>,
    /// Number of cells per axis.
    pub dims: [i32; D],
    /// Axes along which the domain is periodic with period `dims · cell_size`.
    pub periodic: [bool; D],
    /// Cells searched on each side of a particle's cell: the support spans
    /// `reach` cells.
    pub reach: i32,
}

impl<const D: usize> GridSpec<D> {
    /// A grid covering the box `[min, max]` whose cells are `support / reach`
    /// or a little larger, searched `reach` cells on each side: `reach = 1`
    /// is the paper's grid of cell size `2h`; `reach = 2` halves the cell and
    /// visits 5^D smaller cells, fewer candidate pairs in all. On a periodic
    /// axis the cells tile `max − min` exactly, which needs at least
    /// `2·reach + 1` cells.
    pub fn new(min: VecD<D>, max: VecD<D>, support: Real, periodic: [bool; D], reach: i32) -> Self {
        assert!((1..=2).contains(&reach), "reach must be 1 or 2");
        let cell = support / reach as Real;
        let mut cell_size = VecD::<D>::repeat(cell);
        let mut dims = [1i32; D];
        for k in 0..D {
            let len = (max[k] - min[k]).max(cell);
            if periodic[k] {
                let n = (len / cell).floor().max(1.0) as i32;
                assert!(
                    n > 2 * reach,
                    "a periodic axis needs a length of at least 3 kernel supports"
                );
                dims[k] = n;
                cell_size[k] = len / n as Real;
            } else {
                dims[k] = (len / cell).ceil().max(1.0) as i32;
            }
        }
        Self {
            origin: min,
            cell_size,
            dims,
            periodic,
            reach,
        }
    }

    /// Total number of cells.
    pub fn cell_count(&self) -> usize {
        self.dims.iter().map(|&d| d as usize).product()
    }

    /// Period along each axis (m); meaningful on periodic axes only.
    pub fn period(&self) -> VecD<D> {
        VecD::<D>::from_fn(|k, _| self.dims[k] as Real * self.cell_size[k])
    }

    /// Integer cell coordinates of a point, clamped (or wrapped) into the grid.
    #[inline]
    pub fn cell_coords(&self, p: &VecD<D>) -> [i32; D] {
        let mut c = [0i32; D];
        for k in 0..D {
            let f = ((p[k] - self.origin[k]) / self.cell_size[k]).floor();
            let i = if f.is_finite() { f as i32 } else { 0 };
            c[k] = if self.periodic[k] {
                i.rem_euclid(self.dims[k])
            } else {
                i.clamp(0, self.dims[k] - 1)
            };
        }
        c
    }

    /// Linear index of cell coordinates (axis 0 fastest).
    #[inline]
    pub fn linear(&self, c: &[i32; D]) -> usize {
        let mut idx = 0usize;
        for k in (0..D).rev() {
            idx = idx * self.dims[k] as usize + c[k] as usize;
        }
        idx
    }

    /// Wraps a position into the periodic axes' period.
    #[inline]
    pub fn wrap(&self, p: &mut VecD<D>) {
        for k in 0..D {
            if self.periodic[k] {
                let len = self.dims[k] as Real * self.cell_size[k];
                let mut x = (p[k] - self.origin[k]).rem_euclid(len);
                if x >= len {
                    x = 0.0;
                }
                p[k] = self.origin[k] + x;
            }
        }
    }
}

/// Most ranges a neighbourhood can have: `(2·reach+1)^(D−1)` rows of up to
/// three pieces (split at a periodic seam).
const MAX_RANGES: usize = 75;

/// The up to `(2·reach+1)^D` cell ranges around a cell, each with the shift to add to
/// the positions of its particles (non-zero across a periodic seam). Along
/// axis 0 adjacent cells are merged into one contiguous range.
#[derive(Clone, Copy, Debug)]
pub struct NeighbourRanges<const D: usize> {
    len: usize,
    start: [u32; MAX_RANGES],
    end: [u32; MAX_RANGES],
    shift: [VecD<D>; MAX_RANGES],
}

impl<const D: usize> NeighbourRanges<D> {
    /// The shift of each range, indexed like [`Self::iter`].
    #[inline]
    pub fn shifts(&self) -> &[VecD<D>] {
        &self.shift[..self.len]
    }

    /// The ranges as `(start..end, shift)`.
    #[inline]
    pub fn iter(&self) -> impl Iterator<Item = (std::ops::Range<usize>, &VecD<D>)> {
        (0..self.len).map(|r| (self.start[r] as usize..self.end[r] as usize, &self.shift[r]))
    }
}

/// Particles binned into a [`GridSpec`] by counting sort.
#[derive(Clone, Debug)]
pub struct CellGrid<const D: usize> {
    spec: GridSpec<D>,
    /// `cell_start[c]..cell_start[c+1]` are the sorted indices in cell `c`.
    cell_start: Vec<u32>,
    /// Cell of each particle, in input order.
    cell_of: Vec<u32>,
    /// `order[sorted] = input index`.
    order: Vec<u32>,
}

impl<const D: usize> CellGrid<D> {
    /// An empty grid of the given geometry.
    pub fn new(spec: GridSpec<D>) -> Self {
        Self {
            spec,
            cell_start: vec![0; spec.cell_count() + 1],
            cell_of: Vec::new(),
            order: Vec::new(),
        }
    }

    /// The grid geometry.
    pub fn spec(&self) -> &GridSpec<D> {
        &self.spec
    }

    /// Bins `positions` by counting sort. Afterwards [`Self::order`] maps
    /// sorted slots to input indices; the caller permutes its arrays with it
    /// (see [`permute`]) so that cell ranges index the reordered arrays.
    pub fn rebuild(&mut self, positions: &[VecD<D>]) {
        let spec = self.spec;
        self.cell_of.resize(positions.len(), 0);
        self.cell_of
            .par_iter_mut()
            .zip(positions.par_iter())
            .with_min_len(4096)
            .for_each(|(c, p)| *c = spec.linear(&spec.cell_coords(p)) as u32);
        let starts = &mut self.cell_start;
        starts.iter_mut().for_each(|s| *s = 0);
        for &c in &self.cell_of {
            starts[c as usize + 1] += 1;
        }
        for c in 1..starts.len() {
            starts[c] += starts[c - 1];
        }
        self.order.resize(positions.len(), 0);
        // Scatter: reuse the first n+1 … slots as write cursors.
        let mut cursor: Vec<u32> = starts[..starts.len() - 1].to_vec();
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut cursor[c as usize];
            self.order[*slot as usize] = i as u32;
            *slot += 1;
        }
    }

    /// `order[sorted] = input index` of the last rebuild.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Sorted index range of the particles in linear cell `c`.
    #[inline]
    pub fn cell_range(&self, c: usize) -> std::ops::Range<usize> {
        self.cell_start[c] as usize..self.cell_start[c + 1] as usize
    }

    /// The cell ranges whose particles may lie within one cell size of a
    /// point in cell `c`.
    #[inline]
    pub fn neighbour_ranges(&self, c: [i32; D]) -> NeighbourRanges<D> {
        self.ranges(c, false)
    }

    /// Half of [`Self::neighbour_ranges`], for visiting every pair once:
    /// the cells whose offset from `c` is lexicographically positive
    /// (highest axis first), plus the run starting at `c` itself along
    /// axis 0. That run is always range 0 and starts at `c`'s first
    /// particle: a particle `i` of `c` pairs with the `j > i` of it.
    #[inline]
    pub fn half_neighbour_ranges(&self, c: [i32; D]) -> NeighbourRanges<D> {
        self.ranges(c, true)
    }

    #[inline]
    fn ranges(&self, c: [i32; D], half: bool) -> NeighbourRanges<D> {
        let spec = &self.spec;
        let period = spec.period();
        let mut out = NeighbourRanges {
            len: 0,
            start: [0; MAX_RANGES],
            end: [0; MAX_RANGES],
            shift: [VecD::<D>::zeros(); MAX_RANGES],
        };
        let reach = spec.reach;
        let width = (2 * reach + 1) as usize;
        let n0 = spec.dims[0];
        let mut push = |cc: &[i32; D], shift: &VecD<D>, lo: i32, hi: i32, s0: Real| {
            let mut a = *cc;
            a[0] = lo;
            let mut b = *cc;
            b[0] = hi;
            let start = self.cell_start[spec.linear(&a)];
            let end = self.cell_start[spec.linear(&b) + 1];
            if end > start {
                let mut s = *shift;
                s[0] = s0;
                out.start[out.len] = start;
                out.end[out.len] = end;
                out.shift[out.len] = s;
                out.len += 1;
            }
        };
        if half {
            // The own row, from the own cell forward.
            let zero = VecD::<D>::zeros();
            let hi = c[0] + reach;
            push(&c, &zero, c[0], hi.min(n0 - 1), 0.0);
            if spec.periodic[0] && hi >= n0 {
                push(&c, &zero, 0, hi - n0, period[0]);
            }
        }
        // Iterate offsets on axes 1..D; along axis 0 build merged runs.
        let others = width.pow(D as u32 - 1);
        'outer: for o in 0..others {
            let mut cc = c;
            let mut shift = VecD::<D>::zeros();
            let mut rem = o;
            // Sign of the row offset, highest axis first.
            let mut sign = 0;
            for k in 1..D {
                let d = (rem % width) as i32 - reach;
                rem /= width;
                if d != 0 {
                    sign = d.signum();
                }
                let mut v = c[k] + d;
                if v < 0 || v >= spec.dims[k] {
                    if !spec.periodic[k] {
                        continue 'outer;
                    }
                    // Neighbour across the seam: its particles sit one period
                    // away on the other side.
                    shift[k] = if v < 0 { -period[k] } else { period[k] };
                    v = v.rem_euclid(spec.dims[k]);
                }
                cc[k] = v;
            }
            if half && sign <= 0 {
                continue;
            }
            let (lo, hi) = (c[0] - reach, c[0] + reach);
            push(&cc, &shift, lo.max(0), hi.min(n0 - 1), 0.0);
            if spec.periodic[0] {
                if lo < 0 {
                    push(&cc, &shift, n0 + lo, n0 - 1, -period[0]);
                }
                if hi >= n0 {
                    push(&cc, &shift, 0, hi - n0, period[0]);
                }
            }
        }
        out
    }

    /// Calls `f(j, r_ij)` for every sorted particle `j` with
    /// `|r_ij| < radius ≤ reach · min cell size`, where `r_ij = p − (x_j + shift)`.
    #[inline]
    pub fn for_each_within(
        &self,
        positions: &[VecD<D>],
        p: &VecD<D>,
        radius: Real,
        mut f: impl FnMut(usize, VecD<D>),
    ) {
        let r2max = radius * radius;
        let ranges = self.neighbour_ranges(self.spec.cell_coords(p));
        for (range, shift) in ranges.iter() {
            for j in range {
                let r = p - (positions[j] + shift);
                if r.norm_squared() < r2max {
                    f(j, r);
                }
            }
        }
    }
}

/// Reorders `data` so that `data_new[s] = data_old[order[s]]`, using
/// `scratch` as the target buffer (swapped in afterwards).
pub fn permute<T: Copy + Send + Sync>(data: &mut Vec<T>, order: &[u32], scratch: &mut Vec<T>) {
    scratch.clear();
    scratch.par_extend(
        order
            .par_iter()
            .with_min_len(4096)
            .map(|&o| data[o as usize]),
    );
    std::mem::swap(data, scratch);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator (SplitMix64) so the test needs no
    /// extra dependency.
    fn uniform(state: &mut u64) -> f32 {
        *state = state.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }

    fn check_against_brute_force<const D: usize>(periodic: [bool; D], seed: u64) {
        for reach in [1, 2] {
            check_reach::<D>(periodic, seed, reach);
        }
    }

    fn check_reach<const D: usize>(periodic: [bool; D], seed: u64, reach: i32) {
        let support = 0.1f32;
        let min = VecD::<D>::zeros();
        let max = VecD::<D>::repeat(0.5);
        let spec = GridSpec::new(min, max, support, periodic, reach);
        let period = spec.period();
        let mut s = seed;
        let mut pts: Vec<VecD<D>> = Vec::new();
        for i in 0..600 {
            let mut p = VecD::<D>::from_fn(|_, _| uniform(&mut s) * 0.7 - 0.1);
            match i % 6 {
                // Exactly on a cell face.
                0 => p[0] = (uniform(&mut s) * 5.0).floor() * support,
                1 => p[D - 1] = 0.3,
                _ => {}
            }
            // Strays outside the grid on non-periodic axes; wrap the others.
            spec.wrap(&mut p);
            pts.push(p);
        }
        let mut grid = CellGrid::new(spec);
        grid.rebuild(&pts);
        let mut sorted = pts.clone();
        permute(&mut sorted, grid.order(), &mut Vec::new());
        for (i, p) in sorted.iter().enumerate() {
            let mut found = Vec::new();
            grid.for_each_within(&sorted, p, support, |j, _| found.push(grid.order()[j]));
            found.sort_unstable();
            let mut expected = Vec::new();
            for (j, q) in pts.iter().enumerate() {
                let mut r = p - q;
                for k in 0..D {
                    if periodic[k] {
                        r[k] -= (r[k] / period[k]).round() * period[k];
                    }
                }
                if r.norm_squared() < support * support {
                    expected.push(j as u32);
                }
            }
            assert_eq!(found, expected, "particle {i} at {p:?}");
        }
    }

    /// Every pair within the support is visited exactly once by the half
    /// stencil (as `(i, j)` with `j > i` in the own cell, any `j` elsewhere).
    fn check_half_stencil<const D: usize>(periodic: [bool; D], seed: u64, reach: i32) {
        let support = 0.1f32;
        let spec = GridSpec::new(
            VecD::<D>::zeros(),
            VecD::<D>::repeat(0.5),
            support,
            periodic,
            reach,
        );
        let mut s = seed;
        let mut pts: Vec<VecD<D>> = (0..400)
            .map(|_| {
                let mut p = VecD::<D>::from_fn(|_, _| uniform(&mut s) * 0.7 - 0.1);
                spec.wrap(&mut p);
                p
            })
            .collect();
        let mut grid = CellGrid::new(spec);
        grid.rebuild(&pts);
        permute(&mut pts, grid.order(), &mut Vec::new());
        let mut seen = std::collections::HashMap::new();
        for (i, p) in pts.iter().enumerate() {
            let ranges = grid.half_neighbour_ranges(spec.cell_coords(p));
            for (k, (range, shift)) in ranges.iter().enumerate() {
                let start = if k == 0 {
                    range.start.max(i + 1)
                } else {
                    range.start
                };
                for (j, q) in pts.iter().enumerate().take(range.end).skip(start) {
                    if (p - (q + shift)).norm_squared() < support * support {
                        *seen.entry((i.min(j), i.max(j))).or_insert(0) += 1;
                    }
                }
            }
        }
        let mut full = 0;
        for (i, p) in pts.iter().enumerate() {
            grid.for_each_within(&pts, p, support, |j, _| {
                if j > i {
                    full += 1;
                    assert_eq!(seen.get(&(i, j)), Some(&1), "pair ({i}, {j})");
                }
            });
        }
        assert_eq!(full, seen.len());
    }

    #[test]
    fn half_stencil_visits_every_pair_once() {
        for reach in [1, 2] {
            check_half_stencil::<2>([false, false], 7, reach);
            check_half_stencil::<2>([true, true], 8, reach);
            check_half_stencil::<3>([false, false, false], 9, reach);
            check_half_stencil::<3>([true, false, true], 10, reach);
        }
    }

    #[test]
    fn grid_neighbours_match_brute_force_2d_and_3d() {
        check_against_brute_force::<2>([false, false], 1);
        check_against_brute_force::<3>([false, false, false], 2);
    }

    #[test]
    fn grid_neighbours_match_brute_force_across_periodic_seams() {
        check_against_brute_force::<2>([true, false], 3);
        check_against_brute_force::<3>([true, false, true], 4);
        check_against_brute_force::<3>([false, true, false], 5);
    }
}
