//! [`Greedy`]: no partition; the robots choose in turn (ascending id), each the reachable cell
//! of highest `M` in the whole free space whose footprint does not touch a footprint an
//! earlier robot claimed this iteration (a footprint: the cell centres within the robot's
//! sensing radius `R` of the goal cell's centre; two footprints touch when the goal centres are
//! at most `R_a + R_b` apart), so two robots never chase one cell or sense the same place.

use super::cells::{sort_by_mass, FreeSpace};
use super::{walk, Choice, PlanContext, Strategy, Walk};
use crate::error::Result;
use crate::navfn::NavField;
use crate::sim::Robot;
use crate::voronoi::LabelField;

/// The robots walk one order of the free cells, highest `M` first, in turn, each skipping the
/// footprints claimed before it.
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
        let w = grid.width;
        let (labels, cells) = self.free.get(grid);
        let order = greedy_order(cells, ctx.map()?);
        let n = ctx.robots.len();
        ctx.fields.resize_with(n, NavField::default);
        let centre = |c: u32| [(c as usize % w) as f64 + 0.5, (c as usize / w) as f64 + 0.5];
        // (goal centre, radius) of the robots that chose before
        let mut claimed: Vec<([f64; 2], f64)> = Vec::with_capacity(n);
        let mut out = Vec::with_capacity(n);
        for (i, r) in ctx.robots.iter().enumerate() {
            if !ctx.replan[i] {
                out.push(None);
                continue;
            }
            let reach = ctx.team[r.id as usize].sensing_radius;
            let field = &mut ctx.fields[i];
            field.prepare(labels, 0, labels.boxes[0]);
            let free_of_claims = order.iter().copied().filter(|&c| {
                let p = centre(c);
                claimed.iter().all(|(q, rq)| {
                    let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                    d2 > (reach + rq) * (reach + rq)
                })
            });
            let choice = match walk(field, w, r.position, r.home, free_of_claims, usize::MAX) {
                Walk::Goal(c) => Some(c),
                _ => None,
            };
            if let Some(c) = choice {
                claimed.push((centre(c.cell), reach));
            }
            out.push(choice);
        }
        Ok(out)
    }
}

/// [`Greedy`]'s order: the `free` cells ([`super::free_cells`]) from the highest `M` down
/// (ties: lowest index).
pub fn greedy_order(free: &[u32], pod: &[f32]) -> Vec<u32> {
    let mut cells = free.to_vec();
    sort_by_mass(&mut cells, pod);
    cells
}
