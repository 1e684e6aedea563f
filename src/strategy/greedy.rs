//! [`Greedy`]: no partition; every robot heads for the reachable cell of highest `M` in the
//! whole free space.

use super::cells::{sort_by_mass, FreeSpace};
use super::{Choice, PlanContext, Strategy};
use crate::error::Result;
use crate::sim::Robot;
use crate::voronoi::LabelField;

/// Every robot walks one shared order of the free cells, highest `M` first.
#[derive(Clone, Debug, Default)]
pub struct Greedy {
    /// The free space as one region and its cells, made on first use.
    free: FreeSpace,
}

impl Strategy for Greedy {
    fn name(&self) -> &str {
        super::BuiltIn::Greedy.name()
    }

    fn is_partitioned(&self) -> bool {
        false
    }

    fn region<'a>(
        &'a self,
        partition: &'a LabelField,
        _: &Robot,
        i: usize,
    ) -> (&'a LabelField, usize) {
        self.free.region(partition, i)
    }

    fn plan(&mut self, ctx: &mut PlanContext<'_>) -> Result<Vec<Option<Choice>>> {
        let grid = ctx.grid;
        let (labels, cells) = self.free.get(grid);
        // one order of the free cells for every robot (no copy per robot)
        let order = greedy_order(cells, ctx.map()?);
        Ok(ctx.first_reachable(|_| (labels, 0), |_, _, _, _| (&order[..]).into()))
    }
}

/// [`Greedy`]: the `free` cells ([`super::free_cells`]) from the highest `M` down (ties:
/// lowest index).
pub fn greedy_order(free: &[u32], pod: &[f32]) -> Vec<u32> {
    let mut cells = free.to_vec();
    sort_by_mass(&mut cells, pod);
    cells
}
