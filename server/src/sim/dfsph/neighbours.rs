//! Per-step neighbour lists in compressed rows: for each fluid particle `i`
//! the indices `j` within the kernel support, with the kernel value `W_ij`
//! and gradient `∇_i W_ij` of each pair precomputed, so the factor
//! computation and every solver iteration reuse them instead of searching
//! the grid again. Fluid, static boundary and moving solid neighbours live
//! in separate lists.
//! The rows are kept in blocks of [`MIN_CHUNK`] particles, each block
//! filled by one task in a single grid search (no counting pass); after
//! warm-up, rebuilding allocates nothing.

use crate::sim::grid::CellGrid;
use crate::sim::kernel::CubicSpline;
use crate::sim::{Real, VecD};
use rayon::prelude::*;

/// Particles per task below which a build or a sum stays on one thread.
pub(super) const MIN_CHUNK: usize = 512;

/// The rows of [`MIN_CHUNK`] consecutive particles.
#[derive(Clone, Debug, Default)]
struct Block<const D: usize> {
    /// `offsets[k]..offsets[k + 1]` are the pairs of the block's particle `k`.
    offsets: Vec<u32>,
    /// Neighbour index of each pair (in the other set's sorted order).
    index: Vec<u32>,
    /// `W_ij` of each pair (1/m^D).
    w: Vec<Real>,
    /// `∇_i W_ij` of each pair (1/m^(D+1)).
    grad: Vec<VecD<D>>,
    /// Candidates of the cell being searched.
    candidates: Vec<(u32, u32)>,
}

/// The neighbours of every particle of one set among another.
#[derive(Clone, Debug, Default)]
pub struct PairList<const D: usize> {
    /// Rows of particles `b·MIN_CHUNK ..` in block `b` (only the first
    /// `len` blocks are in use; the rest keep their memory).
    blocks: Vec<Block<D>>,
    /// Blocks in use.
    len: usize,
}

impl<const D: usize> PairList<D> {
    /// The pairs of particle `i`: neighbour indices, kernel values, gradients.
    #[inline]
    pub fn of(&self, i: usize) -> (&[u32], &[Real], &[VecD<D>]) {
        let b = &self.blocks[i / MIN_CHUNK];
        let k = i % MIN_CHUNK;
        let r = b.offsets[k] as usize..b.offsets[k + 1] as usize;
        (&b.index[r.clone()], &b.w[r.clone()], &b.grad[r])
    }

    /// Number of neighbours of particle `i`.
    #[inline]
    pub fn count(&self, i: usize) -> usize {
        let b = &self.blocks[i / MIN_CHUNK];
        let k = i % MIN_CHUNK;
        (b.offsets[k + 1] - b.offsets[k]) as usize
    }

    /// Lists, for every point of `targets`, the points of `sources` (binned
    /// in `grid`, sorted order) closer than the kernel support; with
    /// `skip_self` the pair `(i, i)` is left out (targets and sources are the
    /// same set). One task per block of targets, one grid search per target.
    pub fn build(
        &mut self,
        targets: &[VecD<D>],
        grid: &CellGrid<D>,
        sources: &[VecD<D>],
        kernel: &CubicSpline<D>,
        skip_self: bool,
    ) {
        let n = targets.len();
        self.len = n.div_ceil(MIN_CHUNK);
        if self.blocks.len() < self.len {
            self.blocks.resize_with(self.len, Block::default);
        }
        if sources.is_empty() {
            // No neighbours for anyone (no walls, no moving solids): empty
            // rows without searching the grid.
            self.blocks[..self.len]
                .iter_mut()
                .enumerate()
                .for_each(|(b, block)| {
                    let rows = MIN_CHUNK.min(n - b * MIN_CHUNK);
                    block.offsets.clear();
                    block.offsets.resize(rows + 1, 0);
                    block.index.clear();
                    block.w.clear();
                    block.grad.clear();
                });
            return;
        }
        let r2max = kernel.support() * kernel.support();
        let spec = grid.spec();
        self.blocks[..self.len]
            .par_iter_mut()
            .enumerate()
            .for_each(|(b, block)| {
                let lo = b * MIN_CHUNK;
                let hi = (lo + MIN_CHUNK).min(n);
                let Block {
                    offsets,
                    index,
                    w,
                    grad,
                    candidates,
                } = block;
                offsets.clear();
                index.clear();
                w.clear();
                grad.clear();
                offsets.push(0);
                let mut cell = None;
                let mut ranges = None;
                for (i, &p) in targets.iter().enumerate().take(hi).skip(lo) {
                    let c = spec.cell_coords(&p);
                    if cell != Some(c) {
                        cell = Some(c);
                        let r = grid.neighbour_ranges(c);
                        let count = r.iter().map(|(run, _)| run.len()).sum::<usize>();
                        if candidates.len() < count {
                            candidates.resize(count, (0, 0));
                        }
                        ranges = Some(r);
                    }
                    let Some(ranges) = &ranges else { continue };
                    // Branch-free compaction of the candidates within
                    // reach (index and range), then the kernel of each.
                    let mut found = 0;
                    for (k, (run, shift)) in ranges.iter().enumerate() {
                        let q = p - shift;
                        for (j, x) in sources[run.clone()].iter().enumerate() {
                            let j = run.start + j;
                            candidates[found] = (j as u32, k as u32);
                            let keep = (q - x).norm_squared() < r2max && !(skip_self && j == i);
                            found += usize::from(keep);
                        }
                    }
                    let shifts = ranges.shifts();
                    let kept = &candidates[..found];
                    let first = grad.len();
                    index.extend(kept.iter().map(|&(j, _)| j));
                    grad.extend(
                        kept.iter()
                            .map(|&(j, k)| p - shifts[k as usize] - sources[j as usize]),
                    );
                    w.resize(first + found, 0.0);
                    for (wij, g) in w[first..].iter_mut().zip(&mut grad[first..]) {
                        let (value, factor) = kernel.w_and_grad_factor(g.norm());
                        *wij = value;
                        *g *= factor;
                    }
                    offsets.push(index.len() as u32);
                }
                offsets.resize(hi - lo + 1, index.len() as u32);
            });
    }
}

/// The fluid-fluid and fluid-boundary lists of one step.
#[derive(Clone, Debug, Default)]
pub struct Neighbours<const D: usize> {
    /// Fluid neighbours of each fluid particle (without itself).
    pub fluid: PairList<D>,
    /// Static boundary neighbours of each fluid particle.
    pub boundary: PairList<D>,
    /// Moving solids' boundary neighbours of each fluid particle.
    pub solid: PairList<D>,
}

impl<const D: usize> Neighbours<D> {
    /// Neighbours of particle `i` in all three lists.
    #[inline]
    pub fn count(&self, i: usize) -> usize {
        self.fluid.count(i) + self.boundary.count(i) + self.solid.count(i)
    }
}
