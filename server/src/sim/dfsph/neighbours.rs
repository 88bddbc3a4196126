//! Neighbour lists in compressed rows: for each fluid particle `i` the
//! indices `j` within the kernel support, with the kernel value `W_ij` and
//! gradient `∇_i W_ij` of each pair precomputed, so the factor computation
//! and every solver iteration reuse them instead of searching the grid
//! again. Fluid, static boundary and moving solid neighbours live in
//! separate lists.
//!
//! Each list is made in two stages. [`PairList::search`] finds, in the
//! grid, the *candidates* of every particle: the sources closer than a
//! search radius, with the periodic image each lies in. [`PairList::refresh`]
//! keeps, at the current positions, the candidates closer than the kernel
//! support and evaluates the kernel for them. With a search radius of the
//! support plus a skin `s` (a Verlet list), the candidates stay complete
//! until some particle has moved `s/2` since the search: a pair outside
//! the search radius then was at least `support + s` apart, and two moves
//! of less than `s/2` each leave it farther than the support
//! ([`super::Dfsph`] searches again only then). When only a few
//! particles have (a splash, fluid pushed by a probe),
//! [`PairList::patch`] replaces just their rows until the next search:
//! their pairs come from the grid of the last search at their current
//! positions, and each is added to the rows of the particles it came near
//! ([`Movers`]). The rows are kept in blocks of [`MIN_CHUNK`] particles,
//! each block filled by one task without a counting pass; after warm-up
//! nothing is allocated.

use super::lanes::{self, Quad, ViscousFields};
use crate::sim::grid::{CellGrid, NeighbourRanges};
use crate::sim::kernel::CubicSpline;
use crate::sim::{Real, VecD};
use rayon::prelude::*;

/// Particles per task below which a build or a sum stays on one thread.
pub(super) const MIN_CHUNK: usize = 512;

/// The rows of [`MIN_CHUNK`] consecutive particles.
#[derive(Clone, Debug, Default)]
struct Block<const D: usize> {
    /// `candidate_offsets[k]..candidate_offsets[k + 1]` are the candidates
    /// of the block's particle `k`.
    candidate_offsets: Vec<u32>,
    /// Source index of each candidate (in the other set's sorted order).
    candidate_index: Vec<u32>,
    /// Periodic image of each candidate ([`image_code`]).
    candidate_image: Vec<u8>,
    /// `offsets[k]..offsets[k + 1]` are the pairs of the block's particle `k`.
    offsets: Vec<u32>,
    /// Neighbour index of each pair (in the other set's sorted order).
    index: Vec<u32>,
    /// `∇_i W_ij` (1/m^(D+1)) and `W_ij` (1/m^D) of each pair, in the
    /// first `D` lanes and the last ([`Quad`]).
    grad: Vec<Quad>,
    /// Candidates of the cell being searched (index and range).
    scan: Vec<(u32, u32)>,
    /// [`image_code`] of each range of the cell being searched.
    codes: Vec<u8>,
}

/// The code of a periodic image: digit `k` (base 3) is the image's shift
/// along axis `k` in periods, plus one.
fn image_code<const D: usize>(shift: &VecD<D>, period: &VecD<D>) -> u8 {
    (0..D).rev().fold(0u8, |code, k| {
        let periods = if shift[k] == 0.0 {
            0
        } else {
            (shift[k] / period[k]).round() as i32
        };
        code * 3 + (periods + 1) as u8
    })
}

/// The neighbours of every particle of one set among another.
#[derive(Clone, Debug, Default)]
pub struct PairList<const D: usize> {
    /// Rows of particles `b·MIN_CHUNK ..` in block `b` (only the first
    /// `len` blocks are in use; the rest keep their memory).
    blocks: Vec<Block<D>>,
    /// Blocks in use.
    len: usize,
    /// Targets of the last search.
    targets: usize,
    /// Sources of the last refresh: every index its rows hold is below.
    sources: usize,
    /// Shift of each periodic image, indexed by [`image_code`] (m): zero
    /// along the axes that are not periodic.
    images: Vec<VecD<D>>,
    /// The rows the next [`Self::refresh`] takes from [`Self::patch`].
    patch: Patch<D>,
}

/// The particles that moved half the skin or more since the last search:
/// a candidate list no longer holds all their pairs.
#[derive(Clone, Debug, Default)]
pub struct Movers {
    /// Whether each particle moved that far.
    pub flags: Vec<bool>,
    /// Their indices.
    pub list: Vec<u32>,
}

impl Movers {
    /// Marks the particles whose squared displacement `moved2` since the
    /// last search (m²) is at least `limit2`.
    pub fn mark(&mut self, moved2: &[Real], limit2: Real) {
        self.flags.clear();
        self.flags.extend(moved2.iter().map(|&d2| d2 >= limit2));
        self.list.clear();
        self.list.extend(
            self.flags
                .iter()
                .enumerate()
                .filter(|(_, moved)| **moved)
                .map(|(i, _)| i as u32),
        );
    }
}

/// Movers per task of a [`PairList::patch`].
const PATCH_CHUNK: usize = 64;

/// Rows replaced and added by [`PairList::patch`], for the next refresh.
#[derive(Clone, Debug, Default)]
struct Patch<const D: usize> {
    /// Whether the next refresh applies the patch.
    active: bool,
    /// Whether the sources are the targets (the fluid among itself): the
    /// moved sources then leave the candidates of every row.
    moving_sources: bool,
    /// Copy of [`Movers::flags`] of the patch.
    moved: Vec<bool>,
    /// `offsets[i]..offsets[i + 1]` are the patch's candidates of target
    /// `i`: all of a moved target's, a moved source for another.
    offsets: Vec<u32>,
    /// Source index of each patch candidate.
    index: Vec<u32>,
    /// `(target, source)` pairs found by each task, before they are
    /// sorted into rows.
    found: Vec<Vec<(u32, u32)>>,
    /// Candidates of the range being searched, per task.
    scans: Vec<Vec<(u32, u32)>>,
    /// The moved sources binned at their current positions, in a grid of
    /// the search's geometry (when the sources move).
    mover_grid: Option<CellGrid<D>>,
    /// Current positions of the moved sources, in that grid's order (m).
    mover_positions: Vec<VecD<D>>,
    /// Source index of each, in that order.
    mover_index: Vec<u32>,
}

/// Writes into `buffer` the sources of `ranges` (their particles shifted by
/// each range's shift) closer than `sqrt(r2max)` to `p`, but those
/// `exclude` names, as (source index, range number), and returns how many.
/// Branch-free: `buffer` must hold every source of the ranges.
#[inline(always)]
fn collect_within<const D: usize>(
    p: &VecD<D>,
    ranges: &NeighbourRanges<D>,
    sources: &[VecD<D>],
    r2max: Real,
    exclude: impl Fn(usize) -> bool,
    buffer: &mut [(u32, u32)],
) -> usize {
    let mut found = 0;
    for (k, (run, shift)) in ranges.iter().enumerate() {
        let q = p - shift;
        for (j, x) in sources[run.clone()].iter().enumerate() {
            let j = run.start + j;
            buffer[found] = (j as u32, k as u32);
            let keep = (q - x).norm_squared() < r2max && !exclude(j);
            found += usize::from(keep);
        }
    }
    found
}

/// Grows `scan` to hold every source of `ranges` ([`collect_within`]'s
/// buffer).
fn fit_scan<const D: usize>(scan: &mut Vec<(u32, u32)>, ranges: &NeighbourRanges<D>) {
    let count = ranges.iter().map(|(run, _)| run.len()).sum();
    if scan.len() < count {
        scan.resize(count, (0, 0));
    }
}

/// The pairs of one particle in a [`PairList`]. Every index is below the
/// list's source count (the refresh that kept the pair indexed the
/// sources with it), the invariant [`Row::dot`], [`Row::scaled_sum`] and
/// [`Row::viscous_sum`] rest on.
#[derive(Clone, Copy, Debug)]
pub struct Row<'a> {
    /// Neighbour index of each pair (in the other set's sorted order).
    index: &'a [u32],
    /// `∇_i W_ij` and `W_ij` of each pair ([`Block`]'s `grad`).
    grad: &'a [Quad],
    /// Sources of the list at its last refresh.
    sources: usize,
}

impl Row<'_> {
    /// Neighbour index of each pair (in the other set's sorted order).
    #[inline(always)]
    pub fn index(&self) -> &[u32] {
        self.index
    }

    /// `(j, W_ij, ∇_i W_ij)` of each pair.
    #[inline(always)]
    pub fn pairs<const D: usize>(&self) -> impl Iterator<Item = (usize, Real, VecD<D>)> + '_ {
        self.index
            .iter()
            .zip(self.grad)
            .map(|(&j, g)| (j as usize, g.last(), g.vec()))
    }

    /// `Σ_j field_j · ∇_i W_ij` ([`lanes::dot`]) for a `field` of every
    /// source, in lanes as [`Quad::from_vec`] makes them.
    #[inline(always)]
    pub fn dot(&self, field: &[Quad]) -> Real {
        assert!(field.len() >= self.sources, "a value for every source");
        // SAFETY: `grad` is as long as `index` and every index is below
        // `sources` (the type's invariant), which `field` covers.
        unsafe { lanes::dot(self.index, self.grad, field) }
    }

    /// Morris's viscous sum of particle `i` ([`lanes::viscous_sum`]) over
    /// `fields` of every source, the targets' own among them.
    #[inline(always)]
    pub fn viscous_sum(&self, fields: &ViscousFields<'_>, i: usize) -> Quad {
        let covered = fields.x.len().min(fields.v.len()).min(fields.rho.len());
        assert!(covered >= self.sources, "a value for every source");
        // SAFETY: as in `dot`.
        unsafe { lanes::viscous_sum(self.index, self.grad, fields, i) }
    }

    /// `(Σ_j s_j ∇_i W_ij, Σ_j s_j W_ij)` ([`lanes::scaled_sum`]) for a
    /// `scalar` of every source.
    #[inline(always)]
    pub fn scaled_sum(&self, scalar: &[Real]) -> Quad {
        assert!(scalar.len() >= self.sources, "a value for every source");
        // SAFETY: as in `dot`.
        unsafe { lanes::scaled_sum(self.index, self.grad, scalar) }
    }

    /// `(Σ_j ∇_i W_ij, Σ_j W_ij)` and `Σ_j |∇_i W_ij|²`
    /// ([`lanes::moments`]).
    #[inline(always)]
    pub fn moments(&self) -> (Quad, Real) {
        lanes::moments(self.grad)
    }
}

impl<const D: usize> PairList<D> {
    /// The pairs of particle `i`.
    #[inline(always)]
    pub fn of(&self, i: usize) -> Row<'_> {
        let b = &self.blocks[i / MIN_CHUNK];
        let k = i % MIN_CHUNK;
        let r = b.offsets[k] as usize..b.offsets[k + 1] as usize;
        Row {
            index: &b.index[r.clone()],
            grad: &b.grad[r],
            sources: self.sources,
        }
    }

    /// Number of neighbours of particle `i`.
    #[inline(always)]
    pub fn count(&self, i: usize) -> usize {
        let b = &self.blocks[i / MIN_CHUNK];
        let k = i % MIN_CHUNK;
        (b.offsets[k + 1] - b.offsets[k]) as usize
    }

    /// Finds, for every point of `targets`, the candidates among `sources`
    /// (binned in `grid`, sorted order): the points closer than `radius`
    /// (at most the grid's reach), each with its periodic image; with
    /// `skip_self` the pair `(i, i)` is left out (targets and sources are
    /// the same set). One task per block of targets; the cell ranges are
    /// shared by consecutive targets of one cell and the candidates within
    /// reach compacted without branches.
    pub fn search(
        &mut self,
        targets: &[VecD<D>],
        grid: &CellGrid<D>,
        sources: &[VecD<D>],
        radius: Real,
        skip_self: bool,
    ) {
        let n = targets.len();
        self.targets = n;
        self.patch.active = false;
        self.len = n.div_ceil(MIN_CHUNK);
        if self.blocks.len() < self.len {
            self.blocks.resize_with(self.len, Block::default);
        }
        let spec = grid.spec();
        let period = spec.period();
        self.images = (0..3usize.pow(D as u32))
            .map(|code| {
                VecD::<D>::from_fn(|k, _| {
                    let digit = (code / 3usize.pow(k as u32)) % 3;
                    if spec.periodic[k] {
                        (digit as Real - 1.0) * period[k]
                    } else {
                        0.0
                    }
                })
            })
            .collect();
        let r2max = radius * radius;
        // Targets farther than `radius` from the sources' box along a
        // non-periodic axis have no candidates (most of the fluid, for a
        // probe's samples).
        let (low, high) = sources.iter().fold(
            (
                VecD::<D>::repeat(Real::INFINITY),
                VecD::<D>::repeat(Real::NEG_INFINITY),
            ),
            |(lo, hi), x| (lo.inf(x), hi.sup(x)),
        );
        let near = |p: &VecD<D>| {
            (0..D).all(|k| spec.periodic[k] || (p[k] > low[k] - radius && p[k] < high[k] + radius))
        };
        self.blocks[..self.len]
            .par_iter_mut()
            .enumerate()
            .for_each(|(b, block)| {
                let lo = b * MIN_CHUNK;
                let hi = (lo + MIN_CHUNK).min(n);
                let Block {
                    candidate_offsets: offsets,
                    candidate_index: index,
                    candidate_image: image,
                    scan,
                    codes,
                    ..
                } = block;
                offsets.clear();
                index.clear();
                image.clear();
                offsets.push(0);
                if sources.is_empty() {
                    // No neighbours for anyone (no walls, no moving
                    // solids): empty rows without searching the grid.
                    offsets.resize(hi - lo + 1, 0);
                    return;
                }
                let mut cell = None;
                let mut ranges = None;
                for (i, &p) in targets.iter().enumerate().take(hi).skip(lo) {
                    if !near(&p) {
                        offsets.push(index.len() as u32);
                        continue;
                    }
                    let c = spec.cell_coords(&p);
                    if cell != Some(c) {
                        cell = Some(c);
                        let r = grid.neighbour_ranges(c);
                        fit_scan(scan, &r);
                        codes.clear();
                        codes.extend(r.shifts().iter().map(|s| image_code(s, &period)));
                        ranges = Some(r);
                    }
                    let Some(ranges) = &ranges else { continue };
                    let skip = if skip_self { i } else { usize::MAX };
                    let found = collect_within(&p, ranges, sources, r2max, |j| j == skip, scan);
                    let kept = &scan[..found];
                    index.extend(kept.iter().map(|&(j, _)| j));
                    image.extend(kept.iter().map(|&(_, k)| codes[k as usize]));
                    offsets.push(index.len() as u32);
                }
                offsets.resize(hi - lo + 1, index.len() as u32);
            });
    }

    /// Until the next [`Self::refresh`], replaces the candidates of the
    /// targets `movers` names by the sources within `radius` of their
    /// current positions: those binned in `grid` at the last search (the
    /// grid's reach at least `radius`) and, when the sources are the
    /// targets themselves (`moving_sources`), the other movers, binned anew
    /// at their current positions; a mover then leaves the candidates of
    /// every other row and joins those of the targets it came near. The
    /// rows are then exactly those of a search as long as every source that
    /// did not move was binned less than `radius − support` from where it
    /// is (the movers' own displacement is unbounded). Tasks of
    /// [`PATCH_CHUNK`] movers.
    /// Needs a grid without periodic axes.
    pub fn patch(
        &mut self,
        targets: &[VecD<D>],
        grid: &CellGrid<D>,
        sources: &[VecD<D>],
        radius: Real,
        movers: &Movers,
        moving_sources: bool,
    ) {
        let n = targets.len();
        assert_eq!(n, self.targets, "search() before patch()");
        assert_eq!(movers.flags.len(), n, "movers of other targets");
        assert!(
            self.images.iter().all(|s| *s == VecD::<D>::zeros()),
            "a patch needs a grid without periodic axes"
        );
        let Patch {
            active,
            moving_sources: moving,
            moved,
            offsets,
            index,
            found,
            scans,
            mover_grid,
            mover_positions,
            mover_index,
        } = &mut self.patch;
        *active = true;
        *moving = moving_sources;
        moved.clear();
        moved.extend_from_slice(&movers.flags);
        if moving_sources {
            let movers_grid = match mover_grid {
                Some(g) if g.spec() == grid.spec() => g,
                _ => mover_grid.insert(CellGrid::new(*grid.spec())),
            };
            mover_positions.clear();
            mover_positions.extend(movers.list.iter().map(|&f| sources[f as usize]));
            movers_grid.rebuild(mover_positions);
            mover_index.clear();
            mover_index.extend(movers_grid.order().iter().map(|&s| movers.list[s as usize]));
            mover_positions.clear();
            mover_positions.extend(mover_index.iter().map(|&f| sources[f as usize]));
        }
        let (mover_grid, mover_positions, mover_index) =
            (&*mover_grid, &*mover_positions, &*mover_index);
        let tasks = movers.list.len().div_ceil(PATCH_CHUNK);
        if found.len() < tasks {
            found.resize_with(tasks, Vec::new);
            scans.resize_with(tasks, Vec::new);
        }
        let r2max = radius * radius;
        let flags = &movers.flags;
        found[..tasks]
            .par_iter_mut()
            .zip(scans[..tasks].par_iter_mut())
            .zip(movers.list.par_chunks(PATCH_CHUNK))
            .for_each(|((pairs, scan), list)| {
                pairs.clear();
                for &f in list {
                    let p = targets[f as usize];
                    let ranges = grid.neighbour_ranges(grid.spec().cell_coords(&p));
                    fit_scan(scan, &ranges);
                    let exclude = |j: usize| moving_sources && flags[j];
                    let kept = collect_within(&p, &ranges, sources, r2max, exclude, scan);
                    for &(j, _) in &scan[..kept] {
                        pairs.push((f, j));
                        if moving_sources {
                            pairs.push((j, f));
                        }
                    }
                    // The other movers, binned where they are now.
                    let Some(movers_grid) = mover_grid.as_ref().filter(|_| moving_sources) else {
                        continue;
                    };
                    let ranges = movers_grid.neighbour_ranges(movers_grid.spec().cell_coords(&p));
                    fit_scan(scan, &ranges);
                    let itself = |s: usize| mover_index[s] == f;
                    let kept = collect_within(&p, &ranges, mover_positions, r2max, itself, scan);
                    pairs.extend(
                        scan[..kept]
                            .iter()
                            .map(|&(s, _)| (f, mover_index[s as usize])),
                    );
                }
            });
        let pairs = || found[..tasks].iter().flatten();
        // Rows by counting sort: `offsets[t + 1]` counts, then the prefix
        // sum; each pair is placed at its row's running end.
        offsets.clear();
        offsets.resize(n + 1, 0);
        for &(t, _) in pairs() {
            offsets[t as usize + 1] += 1;
        }
        for t in 0..n {
            offsets[t + 1] += offsets[t];
        }
        index.resize(offsets[n] as usize, 0);
        for &(t, j) in pairs() {
            let end = &mut offsets[t as usize];
            index[*end as usize] = j;
            *end += 1;
        }
        // Each running end is now the next row's start: shift back.
        offsets.copy_within(0..n, 1);
        offsets[0] = 0;
    }

    /// Keeps, for every point of `targets` (the same points as at the last
    /// [`Self::search`], moved since), the candidates among `sources`
    /// closer than the kernel support, with `W_ij` and `∇_i W_ij`; after a
    /// [`Self::patch`], with its rows in place of the movers' candidates.
    pub fn refresh(&mut self, targets: &[VecD<D>], sources: &[VecD<D>], kernel: &CubicSpline<D>) {
        assert_eq!(targets.len(), self.targets, "search() before refresh()");
        self.sources = sources.len();
        let r2max = kernel.support() * kernel.support();
        let periodic = self.images.iter().any(|s| *s != VecD::<D>::zeros());
        let images = &self.images;
        let patch = &self.patch;
        self.blocks[..self.len]
            .par_iter_mut()
            .enumerate()
            .for_each(|(b, block)| {
                let lo = b * MIN_CHUNK;
                let Block {
                    candidate_offsets,
                    candidate_index,
                    candidate_image,
                    offsets,
                    index,
                    grad,
                    ..
                } = block;
                let hi = lo + candidate_offsets.len() - 1;
                let added = if patch.active {
                    (patch.offsets[hi] - patch.offsets[lo]) as usize
                } else {
                    0
                };
                // Branch-free compaction into rows as long as all the
                // candidates (grown, never cut: the rows' ends are in
                // `offsets`), then the kernel of the pairs kept.
                let total = candidate_index.len() + added;
                if index.len() < total {
                    index.resize(total, 0);
                    grad.resize(total, Quad::default());
                }
                offsets.clear();
                offsets.push(0);
                let mut found = 0;
                // Local slices: the rows' stores then need no reload of
                // the vectors' headers for every candidate.
                let (kept_index, kept_grad) = (&mut index[..total], &mut grad[..total]);
                // Stores candidate `j` of a target at `q` (shifted by the
                // candidate's image) at `found` and returns the next free
                // place.
                let mut keep = |found: usize, j: u32, q: VecD<D>, excluded: bool| {
                    let r = q - sources[j as usize];
                    kept_index[found] = j;
                    kept_grad[found] = Quad::from_vec(&r);
                    found + usize::from(r.norm_squared() < r2max && !excluded)
                };
                for (k, row) in candidate_offsets.windows(2).enumerate() {
                    let i = lo + k;
                    let p = targets[i];
                    let row = row[0] as usize..row[1] as usize;
                    if !patch.active {
                        for (c, &j) in candidate_index[row.clone()].iter().enumerate() {
                            let q = if periodic {
                                p - images[candidate_image[row.start + c] as usize]
                            } else {
                                p
                            };
                            found = keep(found, j, q, false);
                        }
                    } else {
                        if !patch.moved[i] {
                            for &j in &candidate_index[row] {
                                let excluded = patch.moving_sources && patch.moved[j as usize];
                                found = keep(found, j, p, excluded);
                            }
                        }
                        let added = patch.offsets[i] as usize..patch.offsets[i + 1] as usize;
                        for &j in &patch.index[added] {
                            found = keep(found, j, p, false);
                        }
                    }
                    offsets.push(found as u32);
                }
                lanes::kernel_pass(&mut grad[..found], |r| kernel.w_and_grad_factor(r));
            });
        self.patch.active = false;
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
    #[inline(always)]
    pub fn count(&self, i: usize) -> usize {
        self.fluid.count(i) + self.boundary.count(i) + self.solid.count(i)
    }
}
