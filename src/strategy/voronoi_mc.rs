//! [`VoronoiMc`]: the paper's algorithm (Sec. III-B, stages 2-4): `N` Monte Carlo samples of
//! the robot's Voronoi cell drawn on the backend, ordered by map value; the goal is the best
//! sample whose goal vertex the robot can reach inside its cell.

use super::{walk, Choice, PlanContext, Strategy, Walk};
use crate::error::Result;
use crate::navfn::NavField;
use crate::sampling::{self, Candidates, SampleParams};
use rayon::prelude::*;
use std::time::Instant;

/// The paper's strategy: the best `k` candidates per robot come from the backend
/// ([`crate::backend::Backend::candidates`]); a robot whose `k` are all unreachable walks the
/// rest of its samples in order ([`crate::backend::Backend::all_samples`]).
#[derive(Clone, Debug, Default)]
pub struct VoronoiMc {
    /// The candidates of the current iteration.
    cands: Candidates,
    /// The active robots' ids (the samples' counter words).
    ids: Vec<u32>,
}

impl Strategy for VoronoiMc {
    fn name(&self) -> &str {
        super::BuiltIn::VoronoiMc.name()
    }

    fn bytes_per_cell(&self) -> u64 {
        0
    }

    fn plan(&mut self, ctx: &mut PlanContext<'_>) -> Result<Vec<Option<Choice>>> {
        let t = Instant::now();
        self.sample(ctx)?;
        ctx.sampling_seconds = t.elapsed().as_secs_f64();
        self.walk(ctx)
    }
}

impl VoronoiMc {
    /// Stage 2: the best `k = min(candidates, samples)` Monte Carlo candidates of every robot,
    /// drawn on the backend from the partition of `ctx`.
    pub fn sample(&mut self, ctx: &mut PlanContext<'_>) -> Result<()> {
        self.ids.clear();
        self.ids.extend(ctx.robots.iter().map(|r| r.id));
        let sp = SampleParams::new(ctx.params, ctx.iteration);
        let k = ctx.params.candidates.min(ctx.params.samples).max(1);
        ctx.backend
            .candidates(ctx.partition, &self.ids, &sp, k, &mut self.cands)
    }

    /// Stages 3-4 (after [`VoronoiMc::sample`]): the first reachable candidate of each robot
    /// and its navigation function, the robot's whole sample list when its best `k` are all
    /// unreachable.
    pub fn walk(&mut self, ctx: &mut PlanContext<'_>) -> Result<Vec<Option<Choice>>> {
        let n = ctx.robots.len();
        let w = ctx.grid.width;
        let k = self.cands.k;
        ctx.fields.resize_with(n, NavField::default);
        let (labels, cands, robots, replan) = (ctx.partition, &self.cands, ctx.robots, ctx.replan);
        let walks: Vec<Walk> = ctx
            .fields
            .par_iter_mut()
            .enumerate()
            .map(|(i, field)| {
                if !replan[i] {
                    return Walk::NoGoal;
                }
                field.prepare(labels, i, labels.boxes[i]);
                let r = &robots[i];
                walk(field, w, r.position, r.home, cands.of(i), k)
            })
            .collect();
        let mut all = Vec::new();
        let mut out = Vec::with_capacity(n);
        for (i, plan) in walks.into_iter().enumerate() {
            out.push(match plan {
                Walk::Goal(c) => Some(c),
                Walk::NoGoal => None,
                Walk::Exhausted => {
                    ctx.backend.all_samples(labels, &self.cands, i, &mut all)?;
                    let mut order = Vec::new();
                    sampling::top_k(&all, all.len(), &mut order);
                    let r = robots[i];
                    let rest = order.iter().skip(k).map(|&s| all[s as usize].cell);
                    match walk(&mut ctx.fields[i], w, r.position, r.home, rest, usize::MAX) {
                        Walk::Goal(c) => Some(Choice {
                            rank: c.rank + k,
                            ..c
                        }),
                        _ => None,
                    }
                }
            });
        }
        Ok(out)
    }
}
