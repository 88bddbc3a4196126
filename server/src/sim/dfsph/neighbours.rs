//! Per-step neighbour lists in compressed rows (CSR): for each fluid
//! particle `i` the indices `j` within the kernel support, with the kernel
//! value `W_ij` and gradient `∇_i W_ij` of each pair precomputed, so the
//! factor computation and every solver iteration reuse them instead of
//! searching the grid again. Fluid and boundary neighbours live in separate
//! lists. After warm-up, rebuilding allocates nothing.

use crate::sim::grid::CellGrid;
use crate::sim::kernel::CubicSpline;
use crate::sim::{Real, VecD};
use rayon::prelude::*;

/// Particles per task below which a build or a sum stays on one thread.
pub(super) const MIN_CHUNK: usize = 512;

/// The neighbours of every particle of one set among another.
#[derive(Clone, Debug, Default)]
pub struct PairList<const D: usize> {
    /// `offsets[i]..offsets[i + 1]` are the pairs of particle `i`.
    offsets: Vec<u32>,
    /// Neighbour index of each pair (in the other set's sorted order).
    index: Vec<u32>,
    /// `W_ij` of each pair (1/m^D).
    w: Vec<Real>,
    /// `∇_i W_ij` of each pair (1/m^(D+1)).
    grad: Vec<VecD<D>>,
}

impl<const D: usize> PairList<D> {
    /// The pairs of particle `i`: neighbour indices, kernel values, gradients.
    #[inline]
    pub fn of(&self, i: usize) -> (&[u32], &[Real], &[VecD<D>]) {
        let r = self.offsets[i] as usize..self.offsets[i + 1] as usize;
        (&self.index[r.clone()], &self.w[r.clone()], &self.grad[r])
    }

    /// Number of neighbours of particle `i`.
    #[inline]
    pub fn count(&self, i: usize) -> usize {
        (self.offsets[i + 1] - self.offsets[i]) as usize
    }

    /// Total number of pairs.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// Lists, for every point of `targets`, the points of `sources` (binned
    /// in `grid`, sorted order) closer than the kernel support; with
    /// `skip_self` the pair `(i, i)` is left out (targets and sources are the
    /// same set). Two passes: count, then fill the rows in parallel.
    pub fn build(
        &mut self,
        targets: &[VecD<D>],
        grid: &CellGrid<D>,
        sources: &[VecD<D>],
        kernel: &CubicSpline<D>,
        skip_self: bool,
    ) {
        let n = targets.len();
        let support = kernel.support();
        self.offsets.resize(n + 1, 0);
        self.offsets[0] = 0;
        self.offsets[1..]
            .par_iter_mut()
            .zip(targets.par_iter())
            .enumerate()
            .with_min_len(MIN_CHUNK)
            .for_each(|(i, (count, p))| {
                let mut c = 0u32;
                grid.for_each_within(sources, p, support, |j, _| {
                    c += u32::from(!(skip_self && j == i));
                });
                *count = c;
            });
        for i in 0..n {
            self.offsets[i + 1] += self.offsets[i];
        }
        let total = self.offsets[n] as usize;
        self.index.resize(total, 0);
        self.w.resize(total, 0.0);
        self.grad.resize(total, VecD::<D>::zeros());
        let rows = Rows {
            offsets: &self.offsets,
            targets,
            grid,
            sources,
            kernel,
            skip_self,
        };
        rows.fill(0, n, &mut self.index, &mut self.w, &mut self.grad);
    }
}

/// What filling a range of rows needs.
struct Rows<'a, const D: usize> {
    offsets: &'a [u32],
    targets: &'a [VecD<D>],
    grid: &'a CellGrid<D>,
    sources: &'a [VecD<D>],
    kernel: &'a CubicSpline<D>,
    skip_self: bool,
}

impl<const D: usize> Rows<'_, D> {
    /// Fills rows `lo..hi` into the slices holding exactly their pairs,
    /// splitting the range in halves across threads (safe disjoint borrows,
    /// no allocation).
    fn fill(&self, lo: usize, hi: usize, index: &mut [u32], w: &mut [Real], grad: &mut [VecD<D>]) {
        if hi - lo > MIN_CHUNK {
            let mid = lo + (hi - lo) / 2;
            let split = (self.offsets[mid] - self.offsets[lo]) as usize;
            let (i0, i1) = index.split_at_mut(split);
            let (w0, w1) = w.split_at_mut(split);
            let (g0, g1) = grad.split_at_mut(split);
            rayon::join(
                || self.fill(lo, mid, i0, w0, g0),
                || self.fill(mid, hi, i1, w1, g1),
            );
            return;
        }
        let support = self.kernel.support();
        let mut slot = 0;
        for i in lo..hi {
            self.grid
                .for_each_within(self.sources, &self.targets[i], support, |j, r| {
                    if self.skip_self && j == i {
                        return;
                    }
                    let d = r.norm();
                    index[slot] = j as u32;
                    w[slot] = self.kernel.w(d);
                    grad[slot] = r * self.kernel.grad_factor(d);
                    slot += 1;
                });
        }
        debug_assert_eq!(slot, index.len());
    }
}

/// The fluid-fluid and fluid-boundary lists of one step.
#[derive(Clone, Debug, Default)]
pub struct Neighbours<const D: usize> {
    /// Fluid neighbours of each fluid particle (without itself).
    pub fluid: PairList<D>,
    /// Boundary neighbours of each fluid particle.
    pub boundary: PairList<D>,
}
