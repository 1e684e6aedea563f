//! Cell lists the strategies share: a region's own cells, orders by map value, centroids and
//! the free space as one region.

use crate::grid::Grid;
use crate::voronoi::{CellBox, LabelField, OBSTACLE};

/// The cells of label `me` inside `bx`, row-major.
pub(crate) fn own_cells(labels: &LabelField, me: usize, bx: CellBox) -> Vec<u32> {
    let mut out = Vec::new();
    if bx.is_empty() {
        return out;
    }
    let w = labels.width;
    for r in bx.r0 as usize..=bx.r1 as usize {
        for c in bx.c0 as usize..=bx.c1 as usize {
            if labels.label[r * w + c] == me as i32 {
                out.push((r * w + c) as u32);
            }
        }
    }
    out
}

/// Sorts cells by `M` descending, ties by cell index ascending.
pub(crate) fn sort_by_mass(cells: &mut [u32], pod: &[f32]) {
    cells.sort_unstable_by(|&a, &b| pod[b as usize].total_cmp(&pod[a as usize]).then(a.cmp(&b)));
}

/// The centroid of `cells` (row-major on a grid `w` wide) weighted by `pod`, or with weight 1
/// each when they hold no mass.
pub(crate) fn centroid_of(cells: &[u32], w: usize, pod: &[f32]) -> [f64; 2] {
    let sums = |weight: &dyn Fn(u32) -> f64| {
        let (mut m, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
        for &c in cells {
            let v = weight(c);
            let (r, col) = ((c as usize / w) as f64, (c as usize % w) as f64);
            m += v;
            sx += v * (col + 0.5);
            sy += v * (r + 0.5);
        }
        (m, sx, sy)
    };
    let (mut m, mut sx, mut sy) = sums(&|c| pod[c as usize].max(0.0) as f64);
    if m <= 0.0 {
        // no mass: every cell counts once (m = the number of cells, at least one)
        (m, sx, sy) = sums(&|_| 1.0);
        m = m.max(1.0);
    }
    [sx / m, sy / m]
}

/// The free space as one region (label 0 for every free cell, one box over the grid): what
/// [`super::Greedy`] and [`super::Random`] navigate in.
pub fn free_space_labels(grid: &Grid) -> LabelField {
    let mut bx = CellBox::EMPTY;
    let label = grid
        .blocked
        .iter()
        .enumerate()
        .map(|(i, &b)| {
            if b {
                OBSTACLE
            } else {
                bx.add((i / grid.width) as u32, (i % grid.width) as u32);
                0
            }
        })
        .collect();
    LabelField {
        width: grid.width,
        height: grid.height,
        label,
        boxes: vec![bx],
    }
}

/// The free cells of `grid`, row-major: the candidates of [`super::Greedy`] and
/// [`super::Random`].
pub fn free_cells(grid: &Grid) -> Vec<u32> {
    (0..grid.cells() as u32)
        .filter(|&c| !grid.blocked[c as usize])
        .collect()
}

/// The free space as one region and its cells, made on first use: the region of the
/// strategies without a partition ([`super::Greedy`], [`super::Random`]).
#[derive(Clone, Debug, Default)]
pub(crate) struct FreeSpace(Option<(LabelField, Vec<u32>)>);

impl FreeSpace {
    /// The region (label 0 for every free cell) and the free cells of `grid`.
    pub(crate) fn get(&mut self, grid: &Grid) -> (&LabelField, &[u32]) {
        let (labels, cells) = self
            .0
            .get_or_insert_with(|| (free_space_labels(grid), free_cells(grid)));
        (labels, cells)
    }

    /// The region robot `i` moves in: the free space once made, else its cell of `partition`.
    pub(crate) fn region<'a>(
        &'a self,
        partition: &'a LabelField,
        i: usize,
    ) -> (&'a LabelField, usize) {
        match &self.0 {
            Some((labels, _)) => (labels, 0),
            None => (partition, i),
        }
    }
}
