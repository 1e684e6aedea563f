//! [`VoronoiArgmax`]: the paper's partition and navigation, with the exact maximum of the map
//! over the robot's cell as its goal instead of the best Monte Carlo sample.

use super::cells::{own_cells, sort_by_mass};
use super::{Choice, PlanContext, Strategy};
use crate::error::Result;
use crate::voronoi::LabelField;

/// The goal of robot `i` is the exact maximum of `M` over `D_i` (ties: lowest cell index);
/// the first reachable cell in that order.
#[derive(Clone, Copy, Debug, Default)]
pub struct VoronoiArgmax;

impl Strategy for VoronoiArgmax {
    fn name(&self) -> &str {
        super::BuiltIn::VoronoiArgmax.name()
    }

    fn plan(&mut self, ctx: &mut PlanContext<'_>) -> Result<Vec<Option<Choice>>> {
        ctx.map()?;
        let partition = ctx.partition;
        Ok(ctx.first_reachable(
            |i| (partition, i),
            |_, labels, me, map| argmax_order(labels, me, map).into(),
        ))
    }
}

/// [`VoronoiArgmax`]: the cells of `D_me` from the highest `M` down (ties: lowest
/// cell index first).
pub fn argmax_order(labels: &LabelField, me: usize, pod: &[f32]) -> Vec<u32> {
    let mut cells = own_cells(labels, me, labels.boxes[me]);
    sort_by_mass(&mut cells, pod);
    cells
}
