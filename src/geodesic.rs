//! Geodesic partition and region distances: the partition of the free cells by the fewest
//! 4-connected steps from each robot's home cell over free cells (instead of the Euclidean
//! distance of [`crate::voronoi`]), and the steps from each robot's home to the cells of its
//! own region through that region only.
//!
//! The graph: free cells (not [`Grid::blocked`]), an edge between two free cells that share a
//! side (up, down, left, right).
//!
//! * **Partition** ([`geodesic_labels`]): every free cell goes to the robot of the
//!   lexicographically smallest `(steps from its home, robot index)`; free cells no robot
//!   reaches are [`NOBODY`], obstacles [`OBSTACLE`]. `dist` holds the owner's steps
//!   (`u32::MAX` on [`OBSTACLE`] and [`NOBODY`]). Boxes as in [`crate::voronoi`]: the
//!   bounding box of a robot's cells (which include its home: it is 0 steps away).
//! * **Region distances** ([`region_distances`]): steps from robot `i`'s home to every cell
//!   labelled `i`, moving only through cells labelled `i` (`u32::MAX` elsewhere and where not
//!   reached). A robot whose home is not labelled `i` reaches nothing.
//!
//! The answer is unique: the value of a cell is the minimum over its free neighbours `n` of
//! `(dist(n) + 1, label(n))` (for the region distances: of `dist(n) + 1` over the neighbours
//! of the same label), so any relaxation order that runs to a fixed point gives it.
//!
//! The CPU computes it here with a level-synchronous multi-source breadth-first search: level
//! `d + 1` is every unvisited free neighbour of level `d`, and a cell reached from several
//! cells of level `d` takes the lowest label among them (which is the lowest robot index at
//! that distance). GPU twin: `shaders/geodesic.wgsl` (entry points `init_partition`,
//! `seed_partition`, `relax_partition`, `partition_boxes`, `init_region`, `seed_region`,
//! `relax_region`): Jacobi relaxation `new(c) = min(old(c), min over n of (dist(n) + 1,
//! label(n)))` between two buffers, each `TILE x TILE` tile relaxed to local convergence in
//! workgroup memory, until a pass changes nothing. Both give the unique answer, so they agree
//! bit for bit.

use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::voronoi::{CellBox, LabelField, NOBODY, OBSTACLE};
use rayon::prelude::*;

/// The distance of a cell no robot reaches (and of obstacles).
pub const UNREACHED: u32 = u32::MAX;

/// Checks that `homes` are distinct free cells of `grid`.
pub fn check_homes(grid: &Grid, homes: &[u32]) -> Result<()> {
    for (i, &h) in homes.iter().enumerate() {
        if h as usize >= grid.cells() || grid.blocked[h as usize] {
            return Err(Error::Usage(format!(
                "robot {i}'s home cell {h} is not a free cell of the {} x {} grid",
                grid.width, grid.height
            )));
        }
    }
    let mut sorted = homes.to_vec();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(Error::Usage(format!(
            "two robots share the home cell {}",
            w[0]
        )));
    }
    Ok(())
}

/// Calls `f(n)` for each 4-neighbour `n` of `cell` inside a `w x h` grid.
#[inline(always)]
fn for_neighbours(cell: usize, w: usize, h: usize, mut f: impl FnMut(usize)) {
    let (r, c) = (cell / w, cell % w);
    if r > 0 {
        f(cell - w);
    }
    if r + 1 < h {
        f(cell + w);
    }
    if c > 0 {
        f(cell - 1);
    }
    if c + 1 < w {
        f(cell + 1);
    }
}

/// The geodesic partition of the free cells of `grid` among robots with home cells `homes`
/// (distinct free cells; see the module docs): labels and boxes into `out`, the owner's
/// steps into `dist`.
pub fn geodesic_labels(grid: &Grid, homes: &[u32], out: &mut LabelField, dist: &mut Vec<u32>) {
    let (w, h) = (grid.width, grid.height);
    out.width = w;
    out.height = h;
    out.label.clear();
    out.label.par_extend(
        grid.blocked
            .par_iter()
            .map(|&b| if b { OBSTACLE } else { NOBODY }),
    );
    dist.clear();
    dist.resize(grid.cells(), UNREACHED);
    let label = &mut out.label;
    let mut level: Vec<u32> = homes.to_vec();
    for (i, &c) in homes.iter().enumerate() {
        label[c as usize] = i as i32;
        dist[c as usize] = 0;
    }
    let mut next = Vec::new();
    let mut d = 0u32;
    while !level.is_empty() {
        next.clear();
        for &c in &level {
            let l = label[c as usize];
            for_neighbours(c as usize, w, h, |n| {
                if grid.blocked[n] {
                    return;
                }
                if dist[n] == UNREACHED {
                    dist[n] = d + 1;
                    label[n] = l;
                    next.push(n as u32);
                } else if dist[n] == d + 1 && l < label[n] {
                    label[n] = l;
                }
            });
        }
        std::mem::swap(&mut level, &mut next);
        d += 1;
    }
    label_boxes(out, homes.len());
}

/// The bounding box of every robot's cells (robots `0..n`), from `field.label`: rows in
/// parallel, merged in row order.
pub fn label_boxes(field: &mut LabelField, n: usize) {
    let w = field.width.max(1);
    let rows_per = field
        .height
        .div_ceil(rayon::current_num_threads() * 2)
        .max(1);
    let label = &field.label;
    let parts: Vec<Vec<(u32, CellBox)>> = label
        .par_chunks(w * rows_per)
        .enumerate()
        .map(|(k, chunk)| {
            // runs of one label along a row: one box update per run
            let mut out: Vec<(u32, CellBox)> = Vec::new();
            let mut seen: std::collections::HashMap<u32, usize> = Default::default();
            for (j, row) in chunk.chunks(w).enumerate() {
                let r = (k * rows_per + j) as u32;
                let mut c = 0;
                while c < row.len() {
                    let l = row[c];
                    let start = c;
                    while c < row.len() && row[c] == l {
                        c += 1;
                    }
                    if l < 0 || l as usize >= n {
                        continue;
                    }
                    let slot = *seen.entry(l as u32).or_insert_with(|| {
                        out.push((l as u32, CellBox::EMPTY));
                        out.len() - 1
                    });
                    let b = &mut out[slot].1;
                    b.add(r, start as u32);
                    b.add(r, (c - 1) as u32);
                }
            }
            out
        })
        .collect();
    field.boxes.clear();
    field.boxes.resize(n, CellBox::EMPTY);
    for part in parts {
        for (l, b) in part {
            let e = &mut field.boxes[l as usize];
            *e = e.union(b);
        }
    }
}

/// Steps from each robot's home (`homes[i]`) to every cell labelled `i` in `labels`, moving
/// through cells labelled `i` only; [`UNREACHED`] elsewhere (see the module docs). One
/// breadth-first search per robot, in parallel: the regions are disjoint, so the searches
/// never meet, and the search of robot `i` reads and writes only the cells labelled `i`.
pub fn region_distances(labels: &LabelField, homes: &[u32], dist: &mut Vec<u32>) {
    let (w, h) = (labels.width, labels.height);
    let label = &labels.label;
    dist.clear();
    dist.resize(label.len(), UNREACHED);
    let out = Cells(dist.as_mut_ptr(), dist.len());
    homes.par_iter().enumerate().for_each_init(
        || (Vec::new(), Vec::new()),
        |(level, next): &mut (Vec<u32>, Vec<u32>), (i, &home)| {
            let l = i as i32;
            if label.get(home as usize) != Some(&l) {
                return; // a robot whose home is not its own reaches nothing
            }
            level.clear();
            level.push(home);
            // SAFETY: only this search touches the cells labelled `l` (below, every access is
            // behind `label[n] == l`), and the searches of the other robots other labels.
            unsafe { out.set(home as usize, 0) };
            let mut d = 0u32;
            while !level.is_empty() {
                next.clear();
                for &c in level.iter() {
                    for_neighbours(c as usize, w, h, |n| {
                        // SAFETY: as above, `n` is labelled `l`
                        if label[n] == l && unsafe { out.get(n) } == UNREACHED {
                            unsafe { out.set(n, d + 1) };
                            next.push(n as u32);
                        }
                    });
                }
                std::mem::swap(level, next);
                d += 1;
            }
        },
    );
}

/// The distance array, shared by the per-robot searches of [`region_distances`], each of which
/// reads and writes the cells of its own label only.
#[derive(Clone, Copy)]
struct Cells(*mut u32, usize);

// SAFETY: the searches that share it touch disjoint cells (see `region_distances`).
unsafe impl Send for Cells {}
unsafe impl Sync for Cells {}

impl Cells {
    /// # Safety
    /// No other thread may access cell `i` meanwhile.
    unsafe fn get(self, i: usize) -> u32 {
        debug_assert!(i < self.1);
        unsafe { *self.0.add(i) }
    }

    /// # Safety
    /// No other thread may access cell `i` meanwhile.
    unsafe fn set(self, i: usize, v: u32) {
        debug_assert!(i < self.1);
        unsafe { *self.0.add(i) = v }
    }
}
