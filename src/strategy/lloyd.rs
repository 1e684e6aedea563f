//! [`Lloyd`]: gradient-type coverage (Cortes et al.): each robot heads for the `M`-weighted
//! centroid of its Voronoi cell, re-partitioned every iteration. A deployment algorithm rather
//! than a search: once the robots sit near their centroids they stay.

use super::cells::{centroid_of, own_cells};
use super::{Choice, PlanContext, Strategy};
use crate::error::Result;
use crate::voronoi::LabelField;

/// The goal of robot `i` is the free cell of `D_i` nearest the `M`-weighted centroid of `D_i`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Lloyd;

impl Strategy for Lloyd {
    fn name(&self) -> &str {
        super::BuiltIn::Lloyd.name()
    }

    fn plan(&mut self, ctx: &mut PlanContext<'_>) -> Result<Vec<Option<Choice>>> {
        ctx.map()?;
        let partition = ctx.partition;
        Ok(ctx.first_reachable(
            |i| (partition, i),
            |_, labels, me, map| centroid_order(labels, me, map).into(),
        ))
    }
}

/// The `M`-weighted centroid `(x, y)` of the cells of `D_me` (cell centres; the unweighted
/// centroid when `D_me` holds no mass).
pub fn weighted_centroid(labels: &LabelField, me: usize, pod: &[f32]) -> [f64; 2] {
    centroid_of(&own_cells(labels, me, labels.boxes[me]), labels.width, pod)
}

/// [`Lloyd`]: the cells of `D_me` nearest first to its `M`-weighted centroid (ties:
/// lowest cell index), so the first reachable one is the free cell of `D_me` nearest the
/// centroid.
pub fn centroid_order(labels: &LabelField, me: usize, pod: &[f32]) -> Vec<u32> {
    let w = labels.width;
    let own = own_cells(labels, me, labels.boxes[me]);
    let g = centroid_of(&own, w, pod);
    let mut cells: Vec<(f64, u32)> = own
        .into_iter()
        .map(|c| {
            let (r, col) = ((c as usize / w) as f64, (c as usize % w) as f64);
            ((col + 0.5 - g[0]).powi(2) + (r + 0.5 - g[1]).powi(2), c)
        })
        .collect();
    cells.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    cells.into_iter().map(|(_, c)| c).collect()
}
