//! Per-step neighbour lists in compressed rows: for each fluid particle `i`
//! the indices `j` within the kernel support, with the kernel value `W_ij`
//! and gradient `∇_i W_ij` of each pair precomputed, so the factor
//! computation and every solver iteration reuse them instead of searching
//! the grid again. Fluid and boundary neighbours live in separate lists.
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
    candidates: Vec<(u32, VecD<D>)>,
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
        let support = kernel.support();
        self.blocks[..self.len]
            .par_iter_mut()
            .enumerate()
            .for_each(|(b, block)| {
                let lo = b * MIN_CHUNK;
                let hi = (lo + MIN_CHUNK).min(n);
                // Filled through locals (moved out and back) so that the
                // pushes keep their lengths in registers.
                let mut offsets = std::mem::take(&mut block.offsets);
                let mut index = std::mem::take(&mut block.index);
                let mut w = std::mem::take(&mut block.w);
                let mut grad = std::mem::take(&mut block.grad);
                offsets.clear();
                index.clear();
                w.clear();
                grad.clear();
                offsets.push(0);
                if !sources.is_empty() {
                    let mut row = lo;
                    let candidates = &mut block.candidates;
                    grid.for_each_pair_within(
                        sources,
                        targets,
                        lo..hi,
                        support,
                        candidates,
                        |i, j, r| {
                            while row < i {
                                offsets.push(index.len() as u32);
                                row += 1;
                            }
                            if skip_self && j == i {
                                return;
                            }
                            let (wij, g) = kernel.w_and_grad_factor(r.norm());
                            index.push(j as u32);
                            w.push(wij);
                            grad.push(r * g);
                        },
                    );
                }
                offsets.resize(hi - lo + 1, index.len() as u32);
                *block = Block {
                    offsets,
                    index,
                    w,
                    grad,
                    candidates: std::mem::take(&mut block.candidates),
                };
            });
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
