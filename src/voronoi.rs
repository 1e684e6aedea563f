//! Stage 1: Voronoi labels — the nearest robot to every cell centre (ties to the lowest
//! robot index), with obstacles labelled [`OBSTACLE`]. `D_i` is the set of cells labelled `i`.
//!
//! GPU twin: `shaders/voronoi.wgsl`. Both compute the exact integer argmin of
//! `(squared fixed-point distance, robot index)` (see [`crate::grid`] for the fixed-point
//! convention), so the labels are identical on every backend.
//!
//! # Algorithm: tiled exact search
//! Brute force costs cells x robots. Instead the grid is cut into [`TILE`] x [`TILE`] tiles;
//! for a tile, a robot can only own one of its cells if its smallest distance to the tile is
//! at most the smallest *largest* distance of any robot to the tile. That prunes the robots
//! to a handful of candidates per tile, and each cell takes the exact argmin over them. The
//! pruning is conservative (it never drops the true nearest robot), so the result is the
//! brute-force result. On the CPU first passes prune for `BLOCK`-square blocks and
//! [`SUPER`] x [`SUPER`] super-tiles, so that each tile only looks at its super-tile's
//! candidates and each super-tile at its block's, a tile or quarter drops the candidates that
//! its nearest one beats on all of its cells (`drop_dominated`), and a tile with many
//! candidates is labelled by quarters, each from its own (cost ~ cells x candidates + robots
//! x cells / `BLOCK`^2 instead of cells x robots).
//!
//! # The robot's own cell
//! A discrete partition can give the cell a robot stands in to a neighbour (robot `i` at the
//! far corner of its cell, robot `j` just across the edge). The robot would then stand
//! outside its own `D_i`. So after the argmin, each robot's *home cell* (the cell of `D_i`
//! it ended the last iteration in; homes are distinct because the `D_i` are disjoint) is
//! given to it. The bounding box [`CellBox`] of robot `i` covers the free cells whose argmin is
//! `i`, plus its home cell; the Monte Carlo stage samples in it.

use crate::grid::{centre_fixed, Grid};
use rayon::prelude::*;

/// Label of an obstacle cell.
pub const OBSTACLE: i32 = -1;
/// Label of a free cell no robot owns now: in a geodesic partition
/// ([`crate::geodesic`]) a cell no robot reaches; the simulation may also set it to reserve
/// cells. Like [`OBSTACLE`] it is negative, so code that only asks `label >= 0` treats both
/// alike; figures draw it as plain white.
pub const NOBODY: i32 = -2;
/// Tile side (cells) of the exact tiled search; also the GPU workgroup is TILE x TILE.
pub const TILE: usize = 16;
/// Super-tile side of the CPU's pruning passes (and the rows of one parallel band).
pub const SUPER: usize = 64;
/// Block side of the CPU's first pruning pass (a multiple of [`SUPER`]).
pub(crate) const BLOCK: usize = 4 * SUPER;

/// Inclusive bounding box of cells, `r0..=r1` x `c0..=c1`; empty when `r0 > r1`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct CellBox {
    /// First row.
    pub r0: u32,
    /// First column.
    pub c0: u32,
    /// Last row (inclusive).
    pub r1: u32,
    /// Last column (inclusive).
    pub c1: u32,
}

impl CellBox {
    /// The empty box (grows with [`CellBox::add`]).
    pub const EMPTY: CellBox = CellBox {
        r0: u32::MAX,
        c0: u32::MAX,
        r1: 0,
        c1: 0,
    };
    /// True when no cell was added.
    pub fn is_empty(&self) -> bool {
        self.r0 > self.r1
    }
    /// Grows the box to hold cell `(r, c)`.
    #[inline]
    pub fn add(&mut self, r: u32, c: u32) {
        self.r0 = self.r0.min(r);
        self.c0 = self.c0.min(c);
        self.r1 = self.r1.max(r);
        self.c1 = self.c1.max(c);
    }
    /// The union of two boxes.
    pub fn union(self, o: CellBox) -> CellBox {
        CellBox {
            r0: self.r0.min(o.r0),
            c0: self.c0.min(o.c0),
            r1: self.r1.max(o.r1),
            c1: self.c1.max(o.c1),
        }
    }
    /// Rows spanned.
    pub fn rows(&self) -> usize {
        if self.is_empty() {
            0
        } else {
            (self.r1 - self.r0 + 1) as usize
        }
    }
    /// Columns spanned.
    pub fn cols(&self) -> usize {
        if self.is_empty() {
            0
        } else {
            (self.c1 - self.c0 + 1) as usize
        }
    }
}

/// The partition: one label per cell and one bounding box per robot.
#[derive(Clone, Debug, Default)]
pub struct LabelField {
    /// Grid width.
    pub width: usize,
    /// Grid height.
    pub height: usize,
    /// `label[r * width + c]`: the robot (0-based index among the active robots) owning the
    /// cell, [`OBSTACLE`], or [`NOBODY`] (a free cell no robot owns).
    pub label: Vec<i32>,
    /// Per robot, the box that holds its cells (see the module docs).
    pub boxes: Vec<CellBox>,
}

/// Squared fixed-point distance from cell centre `(r, c)` to a site.
#[inline(always)]
pub fn dist2(r: usize, c: usize, site: [i32; 2]) -> u64 {
    let dx = centre_fixed(c) - site[0] as i64;
    let dy = centre_fixed(r) - site[1] as i64;
    (dx * dx + dy * dy) as u64
}

/// Smallest and largest squared distance from `site` to the cell centres of a rectangle
/// `rows r0..=r1, cols c0..=c1`.
#[inline]
pub fn rect_dist2(r0: usize, c0: usize, r1: usize, c1: usize, site: [i32; 2]) -> (u64, u64) {
    let axis = |lo: usize, hi: usize, s: i32| -> (i64, i64) {
        let (a, b, s) = (centre_fixed(lo), centre_fixed(hi), s as i64);
        let near = if s < a {
            a - s
        } else if s > b {
            s - b
        } else {
            0
        };
        let far = (s - a).abs().max((s - b).abs());
        (near, far)
    };
    let (nx, fx) = axis(c0, c1, site[0]);
    let (ny, fy) = axis(r0, r1, site[1]);
    ((nx * nx + ny * ny) as u64, (fx * fx + fy * fy) as u64)
}

/// The robots (indices into `sites`, taken from `from`) that can own a cell of the rectangle.
pub fn rect_candidates(
    r0: usize,
    c0: usize,
    r1: usize,
    c1: usize,
    sites: &[[i32; 2]],
    from: &[u32],
    out: &mut Vec<u32>,
) {
    let mut bound = u64::MAX;
    for &s in from {
        bound = bound.min(rect_dist2(r0, c0, r1, c1, sites[s as usize]).1);
    }
    out.clear();
    out.extend(
        from.iter()
            .copied()
            .filter(|&s| rect_dist2(r0, c0, r1, c1, sites[s as usize]).0 <= bound),
    );
}

/// Drops from `cands` (ascending robot order, kept) every robot that one candidate beats on
/// every cell of the rectangle `rows r0..=r1, cols c0..=c1`: such a robot owns none of its
/// cells, so the argmin over what is left is the same, ties included. The one tested against
/// is the candidate with the smallest largest distance to the rectangle (the lowest index
/// among equals), most often the owner of every cell; it is found again here, among the few
/// candidates left, rather than tracked in [`rect_candidates`] over all it is given (that
/// measured 2 M more instructions in a 3-iteration run of `synthetic-1000-1024`). A squared
/// distance difference `|c - s'|^2 - |c - s|^2` is affine in the cell centre `c`, so its sign
/// on the four corner centres bounds it on all of them: `s` beats `s'` everywhere when it is
/// positive at every corner, or non-negative at every corner and `s` is the lower index
/// (exact integers).
pub(crate) fn drop_dominated(
    r0: usize,
    c0: usize,
    r1: usize,
    c1: usize,
    sites: &[[i32; 2]],
    cands: &mut Vec<u32>,
) {
    if cands.len() < 2 {
        return;
    }
    let mut best = (u64::MAX, 0u32);
    for &s in cands.iter() {
        let far = rect_dist2(r0, c0, r1, c1, sites[s as usize]).1;
        if far < best.0 {
            best = (far, s);
        }
    }
    let top = best.1;
    let corners = [(r0, c0), (r0, c1), (r1, c0), (r1, c1)];
    let near = corners.map(|(r, c)| dist2(r, c, sites[top as usize]));
    cands.retain(|&s| {
        if s == top {
            return true;
        }
        let site = sites[s as usize];
        let beaten = corners.iter().zip(&near).all(|(&(r, c), &d)| {
            let e = dist2(r, c, site);
            d < e || (d == e && top < s)
        });
        !beaten
    });
}

/// The CPU's counterpart of the `label_tile` kernel: exact labels for the cells of one tile
/// from its `candidates` (ascending robot order), and the owners' `boxes` grown to hold them.
/// `out` is the tile's rows of the label array (row stride `grid.width`, first row `row0`).
/// The kernel takes the argmin over the tile's candidates for every cell; here a tile with
/// more than `SPLIT` candidates is labelled by `QUARTER`-square quarters, each from those
/// that can own one of its cells ([`rect_candidates`] once more, then `drop_dominated`): the
/// same exact argmin, with the same ties, over fewer robots. `scratch` holds a quarter's
/// candidates.
#[allow(clippy::too_many_arguments)]
pub fn label_tile(
    grid: &Grid,
    sites: &[[i32; 2]],
    candidates: &[u32],
    tr0: usize,
    tc0: usize,
    out: &mut [i32],
    row0: usize,
    boxes: &mut [CellBox],
    scratch: &mut Vec<u32>,
) {
    if candidates.len() <= SPLIT {
        label_rect::<TILE>(grid, sites, candidates, tr0, tc0, out, row0, boxes);
        return;
    }
    for qr0 in (tr0..(tr0 + TILE).min(grid.height)).step_by(QUARTER) {
        for qc0 in (tc0..(tc0 + TILE).min(grid.width)).step_by(QUARTER) {
            let qr1 = (qr0 + QUARTER).min(grid.height) - 1;
            let qc1 = (qc0 + QUARTER).min(grid.width) - 1;
            rect_candidates(qr0, qc0, qr1, qc1, sites, candidates, scratch);
            drop_dominated(qr0, qc0, qr1, qc1, sites, scratch);
            label_rect::<QUARTER>(grid, sites, scratch, qr0, qc0, out, row0, boxes);
        }
    }
}

/// Candidates above which [`label_tile`] labels a tile by quarters.
pub(crate) const SPLIT: usize = 2;
/// Side of the quarters of a tile that [`label_tile`] labels apart.
pub(crate) const QUARTER: usize = TILE / 2;

/// Exact labels of the `S x S` cells from `(tr0, tc0)` (clipped to the grid) from
/// `candidates`, and the owners' boxes grown to hold them.
///
/// The GPU compares 64-bit integers; here the same squared distances are computed in `f64`,
/// which is exact for them (coordinates are integers below 2^25, so squares and their sum
/// stay below 2^53) and lets the compiler vectorise the row loop. `candidates` is in
/// ascending robot order, so a strict `<` keeps the lowest index on ties, as the GPU's
/// `(distance, index)` comparison does.
#[allow(clippy::too_many_arguments)]
fn label_rect<const S: usize>(
    grid: &Grid,
    sites: &[[i32; 2]],
    candidates: &[u32],
    tr0: usize,
    tc0: usize,
    out: &mut [i32],
    row0: usize,
    boxes: &mut [CellBox],
) {
    let w = grid.width;
    let tr1 = (tr0 + S).min(grid.height);
    let tc1 = (tc0 + S).min(w);
    let tw = tc1 - tc0;
    if candidates.len() == 1 {
        // One robot can own these cells: no distances needed.
        let s = candidates[0];
        let b = &mut boxes[s as usize];
        for r in tr0..tr1 {
            let row = &mut out[(r - row0) * w + tc0..][..tw];
            let blocked = &grid.blocked[r * w + tc0..][..tw];
            let (mut lo, mut hi) = (usize::MAX, 0);
            for (k, (o, &bl)) in row.iter_mut().zip(blocked).enumerate() {
                *o = if bl { OBSTACLE } else { s as i32 };
                if !bl {
                    lo = lo.min(k);
                    hi = k;
                }
            }
            if lo != usize::MAX {
                b.add(r as u32, (tc0 + lo) as u32);
                b.add(r as u32, (tc0 + hi) as u32);
            }
        }
        return;
    }
    let mut xs = [0f64; S];
    for (k, x) in xs.iter_mut().enumerate().take(tw) {
        *x = centre_fixed(tc0 + k) as f64;
    }
    for r in tr0..tr1 {
        let cy = centre_fixed(r) as f64;
        let mut best = [f64::INFINITY; S];
        let mut who = [0u32; S];
        for &s in candidates {
            let site = sites[s as usize];
            let dy = cy - site[1] as f64;
            let dy2 = dy * dy;
            let sx = site[0] as f64;
            for k in 0..S {
                let dx = xs[k] - sx;
                let d = dx * dx + dy2;
                let better = d < best[k];
                best[k] = if better { d } else { best[k] };
                who[k] = if better { s } else { who[k] };
            }
        }
        let row = &mut out[(r - row0) * w + tc0..][..tw];
        let blocked = &grid.blocked[r * w + tc0..][..tw];
        // One box update per run of equal winners among free cells.
        let mut run: Option<(u32, usize, usize)> = None;
        for k in 0..tw {
            if blocked[k] {
                row[k] = OBSTACLE;
                continue;
            }
            row[k] = who[k] as i32;
            run = match run {
                Some((s, a, _)) if s == who[k] => Some((s, a, k)),
                Some((s, a, b)) => {
                    boxes[s as usize].add(r as u32, (tc0 + a) as u32);
                    boxes[s as usize].add(r as u32, (tc0 + b) as u32);
                    Some((who[k], k, k))
                }
                None => Some((who[k], k, k)),
            };
        }
        if let Some((s, a, b)) = run {
            boxes[s as usize].add(r as u32, (tc0 + a) as u32);
            boxes[s as usize].add(r as u32, (tc0 + b) as u32);
        }
    }
}

/// Computes the labels of every cell for robots at fixed-point `sites` with home cells
/// `homes` (row-major cell indices), on all CPU threads. The candidates are pruned level by
/// level: for `BLOCK`-square blocks from every robot, for [`SUPER`]-square super-tiles
/// from their block's, for tiles from their super-tile's.
pub fn compute_labels(grid: &Grid, sites: &[[i32; 2]], homes: &[u32], out: &mut LabelField) {
    let (w, h, n) = (grid.width, grid.height, sites.len());
    out.width = w;
    out.height = h;
    out.label.resize(w * h, OBSTACLE);
    let all: Vec<u32> = (0..n as u32).collect();
    let band = SUPER * w;
    let partial: Vec<Vec<CellBox>> = out
        .label
        .par_chunks_mut(band)
        .enumerate()
        .map(|(bi, rows)| {
            let mut boxes = vec![CellBox::EMPTY; n];
            let (mut block, mut sup, mut cand, mut scratch) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            let sr0 = bi * SUPER;
            let sr1 = (sr0 + SUPER).min(h) - 1;
            let (br0, br1) = (sr0 / BLOCK * BLOCK, ((sr0 / BLOCK + 1) * BLOCK).min(h) - 1);
            for sc0 in (0..w).step_by(SUPER) {
                if sc0 % BLOCK == 0 {
                    let bc1 = (sc0 + BLOCK).min(w) - 1;
                    rect_candidates(br0, sc0, br1, bc1, sites, &all, &mut block);
                }
                let sc1 = (sc0 + SUPER).min(w) - 1;
                rect_candidates(sr0, sc0, sr1, sc1, sites, &block, &mut sup);
                for tr0 in (sr0..=sr1).step_by(TILE) {
                    for tc0 in (sc0..=sc1).step_by(TILE) {
                        let tr1 = (tr0 + TILE).min(h) - 1;
                        let tc1 = (tc0 + TILE).min(w) - 1;
                        rect_candidates(tr0, tc0, tr1, tc1, sites, &sup, &mut cand);
                        drop_dominated(tr0, tc0, tr1, tc1, sites, &mut cand);
                        label_tile(
                            grid,
                            sites,
                            &cand,
                            tr0,
                            tc0,
                            rows,
                            sr0,
                            &mut boxes,
                            &mut scratch,
                        );
                    }
                }
            }
            boxes
        })
        .collect();
    out.boxes.clear();
    out.boxes.resize(n, CellBox::EMPTY);
    for p in partial {
        for (b, q) in out.boxes.iter_mut().zip(p) {
            *b = b.union(q);
        }
    }
    apply_homes(w, homes, out);
}

/// Gives every robot its home cell and grows its box to hold it (the last step of the stage,
/// shared by every backend).
pub fn apply_homes(width: usize, homes: &[u32], out: &mut LabelField) {
    for (i, &hcell) in homes.iter().enumerate() {
        out.label[hcell as usize] = i as i32;
        let (r, c) = (hcell as usize / width, hcell as usize % width);
        out.boxes[i].add(r as u32, c as u32);
    }
}

#[cfg(test)]
mod tests {
    use super::drop_dominated;
    use crate::grid::{to_fixed, FIXED_SCALE};
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]
        /// `drop_dominated` keeps exactly the candidates that beat its nearest one (smallest
        /// largest distance to the rectangle, lowest index on ties) on at least one cell of
        /// the rectangle, and that one: brute force over every cell. With `ties`, the sites
        /// lie on a half-cell lattice and about half of them mirror an earlier one across a
        /// row or column of cell centres inside the rectangle, so that whole rows or columns
        /// of cells are exactly equidistant from two candidates.
        #[test]
        fn dominated_candidates_are_those_beaten_on_every_cell(
            seed in 0u64..1_000_000, r0 in 0usize..20, c0 in 0usize..20, hr in 0usize..12,
            hc in 0usize..12, n in 1usize..9, ties in proptest::bool::ANY,
        ) {
            let mut state = seed;
            let mut next = || {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (state >> 33) as f64 / (1u64 << 31) as f64
            };
            let (r1, c1) = (r0 + hr, c0 + hc);
            let mut positions: Vec<[f64; 2]> = Vec::new();
            for i in 0..n {
                let (x, y) = (next() * 40.0, next() * 40.0);
                let p = if !ties {
                    [x, y]
                } else if i > 0 && next() < 0.5 {
                    // a mirror of an earlier site across a line of cell centres
                    let q = positions[(next() * i as f64) as usize];
                    if next() < 0.5 {
                        let c = c0 + (next() * (hc + 1) as f64) as usize;
                        [2.0 * (c as f64 + 0.5) - q[0], q[1]]
                    } else {
                        let r = r0 + (next() * (hr + 1) as f64) as usize;
                        [q[0], 2.0 * (r as f64 + 0.5) - q[1]]
                    }
                } else {
                    [(x * 2.0).floor() / 2.0, (y * 2.0).floor() / 2.0]
                };
                positions.push(p);
            }
            let sites: Vec<[i32; 2]> = positions.iter().map(|&p| to_fixed(p)).collect();
            let cands: Vec<u32> = (0..n as u32).filter(|_| next() < 0.8).collect();
            let d = |r: usize, c: usize, s: u32| {
                let [x, y] = sites[s as usize].map(|v| v as f64 / FIXED_SCALE);
                (c as f64 + 0.5 - x).powi(2) + (r as f64 + 0.5 - y).powi(2)
            };
            let cells: Vec<(usize, usize)> =
                (r0..=r1).flat_map(|r| (c0..=c1).map(move |c| (r, c))).collect();
            let far = |s: u32| cells.iter().map(|&(r, c)| d(r, c, s)).fold(0.0, f64::max);
            let mut expect = cands.clone();
            let nearest = cands
                .iter()
                .min_by(|&&a, &&b| far(a).partial_cmp(&far(b)).unwrap().then(a.cmp(&b)));
            if let Some(&top) = nearest {
                expect.retain(|&s| {
                    s == top || cells.iter().any(|&(r, c)| (d(r, c, s), s) < (d(r, c, top), top))
                });
            }
            let mut got = cands.clone();
            drop_dominated(r0, c0, r1, c1, &sites, &mut got);
            prop_assert_eq!(got, expect);
        }
    }
}
