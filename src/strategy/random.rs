//! [`Random`]: no partition; random reachable goals in the free space.

use super::cells::FreeSpace;
use super::{Choice, PlanContext, Strategy};
use crate::error::Result;
use crate::rng::{below, philox4x32_10, seed_key, stream};
use crate::sim::Robot;
use crate::voronoi::LabelField;

/// Each robot draws [`RANDOM_TRIES`] free cells per iteration and takes the first reachable.
#[derive(Clone, Debug, Default)]
pub struct Random {
    /// The free space as one region and its cells, made on first use.
    free: FreeSpace,
}

impl Strategy for Random {
    fn name(&self) -> &str {
        super::BuiltIn::Random.name()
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
        let (seed, it, robots) = (ctx.params.seed, ctx.iteration, ctx.robots);
        Ok(ctx.first_reachable(
            |_| (labels, 0),
            |i, _, _, _| random_goals(cells, seed, robots[i].id, it).into(),
        ))
    }
}

/// Draws per robot and iteration that [`Random`] tries before it gives up (the robot
/// then stays for the iteration).
pub const RANDOM_TRIES: u32 = 64;

/// [`Random`]: [`RANDOM_TRIES`] uniformly random free cells for robot `id` in
/// iteration `iteration`: draw `j` is `free[below(philox([j, id, iteration, RANDOM_GOAL]), n)]`.
pub fn random_goals(free: &[u32], seed: u64, id: u32, iteration: u32) -> Vec<u32> {
    if free.is_empty() {
        return Vec::new();
    }
    (0..RANDOM_TRIES)
        .map(|j| {
            let r = philox4x32_10([j, id, iteration, stream::RANDOM_GOAL], seed_key(seed))[0];
            free[below(r, free.len() as u32) as usize]
        })
        .collect()
}
