//! The CPU backend: the reference kernels of each stage, on all threads (rayon).

use super::{Backend, BackendInfo};
use crate::error::{Error, Result};
use crate::geodesic;
use crate::grid::Grid;
use crate::motion::{self, MotionRates, MotionStep, RateLayout};
use crate::rate::{self, RateRobots, RateScratch};
use crate::sampling::{self, Candidates, Sample, SampleParams};
use crate::sensing::{self, SweepList, MASS_BLOCK};
use crate::voronoi::{self, LabelField};
use rayon::prelude::*;

/// Runs every stage on the CPU.
#[derive(Default)]
pub struct CpuBackend {
    grid: Grid,
    pod: Vec<f32>,
    blocks: Vec<f32>,
    lists: Vec<Vec<u32>>,
    /// [`Backend::sense_listed`]'s counting sort of the seen cells by mass block: each block's
    /// first entry in `by_block`, a cursor per block, and the cells.
    block_start: Vec<u32>,
    cursor: Vec<u32>,
    by_block: Vec<u32>,
    motion: Option<MotionRates>,
    /// The other buffer of the motion sub-steps (swapped with `pod`).
    scratch: Vec<f32>,
    /// Set by [`Backend::advance`]: every block sum is out of date until the next
    /// [`Backend::mass_blocks`].
    stale: bool,
    /// The distances of the last `geodesic_labels` or `region_distances`.
    dist: Vec<u32>,
    /// The rate goals' reused buffers.
    rate: RateScratch,
}

/// Seen cells below which [`Backend::sense_listed`] decays them on one thread (the parallel
/// pass visits every block of the grid).
const PARALLEL_CELLS: usize = 16 * 1024;

/// Mass blocks per parallel task of [`Backend::sense_listed`].
const BLOCKS_PER_TASK: usize = 16;

impl CpuBackend {
    /// A CPU backend (allocates nothing until [`Backend::prepare`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// Re-sums every block, in parallel (each writes its own entry).
    fn resum_all(&mut self) {
        let pod = &self.pod;
        self.blocks.par_iter_mut().enumerate().for_each(|(b, sum)| {
            let lo = b * MASS_BLOCK;
            *sum = sensing::block_sum(&pod[lo..(lo + MASS_BLOCK).min(pod.len())]);
        });
    }
}

impl Backend for CpuBackend {
    fn info(&self) -> BackendInfo {
        BackendInfo {
            kind: "cpu".into(),
            device: format!("{} threads", rayon::current_num_threads()),
        }
    }

    fn prepare(
        &mut self,
        grid: &Grid,
        pod: &[f32],
        _max_robots: usize,
        _max_points: usize,
        _samples: usize,
    ) -> Result<()> {
        self.grid = grid.clone();
        self.pod = pod.to_vec();
        let nb = grid.cells().div_ceil(MASS_BLOCK);
        self.blocks = vec![0.0; nb];
        self.resum_all();
        self.motion = None;
        self.stale = false;
        self.dist.clear();
        Ok(())
    }

    fn labels(&mut self, sites: &[[i32; 2]], homes: &[u32], out: &mut LabelField) -> Result<()> {
        voronoi::compute_labels(&self.grid, sites, homes, out);
        Ok(())
    }

    fn geodesic_labels(
        &mut self,
        homes: &[u32],
        out: &mut LabelField,
        dist: &mut Vec<u32>,
    ) -> Result<()> {
        geodesic::check_homes(&self.grid, homes)?;
        geodesic::geodesic_labels(&self.grid, homes, out, dist);
        self.dist.clone_from(dist);
        Ok(())
    }

    fn set_labels(&mut self, labels: &LabelField) -> Result<()> {
        super::check_partition(&self.grid, labels) // nothing to keep: the labels come with each call
    }

    fn region_distances(
        &mut self,
        labels: &LabelField,
        homes: &[u32],
        dist: &mut Vec<u32>,
    ) -> Result<()> {
        super::check_partition(&self.grid, labels)?;
        super::check_homes_in_grid(&self.grid, homes)?;
        geodesic::region_distances(labels, homes, dist);
        self.dist.clone_from(dist);
        Ok(())
    }

    fn rate_goals(
        &mut self,
        labels: &LabelField,
        robots: &RateRobots,
        out: &mut Vec<Option<u32>>,
    ) -> Result<()> {
        super::check_partition(&self.grid, labels)?;
        if self.dist.len() != self.grid.cells() {
            return Err(Error::Usage(
                "rate_goals before region_distances or geodesic_labels".into(),
            ));
        }
        let input = rate::RateInput {
            width: self.grid.width,
            map: &self.pod,
            labels: &labels.label,
            dist: &self.dist,
            robots,
        };
        rate::rate_goals(&input, &mut self.rate, out)
    }

    fn candidates(
        &mut self,
        labels: &LabelField,
        ids: &[u32],
        params: &SampleParams,
        k: usize,
        out: &mut Candidates,
    ) -> Result<()> {
        let n = ids.len();
        out.start(ids, params, k);
        out.cells.resize(n * k, u32::MAX);
        out.values.resize(n * k, f32::NAN);
        let pod = &self.pod;
        out.cells
            .par_chunks_mut(k)
            .zip(out.values.par_chunks_mut(k))
            .enumerate()
            .for_each_init(
                || (Vec::new(), Vec::new()),
                |(samples, top), (i, (cells, values))| {
                    sampling::draw_samples(
                        &labels.label,
                        labels.width,
                        labels.boxes[i],
                        i as u32,
                        ids[i],
                        params,
                        pod,
                        samples,
                    );
                    sampling::top_k(samples, k, top);
                    cells.fill(u32::MAX);
                    values.fill(f32::NAN);
                    for (j, &s) in top.iter().enumerate() {
                        let smp: Sample = samples[s as usize];
                        cells[j] = smp.cell;
                        values[j] = smp.value().unwrap_or(f32::NAN);
                    }
                },
            );
        Ok(())
    }

    fn all_samples(
        &mut self,
        labels: &LabelField,
        cands: &Candidates,
        robot: usize,
        out: &mut Vec<Sample>,
    ) -> Result<()> {
        sampling::draw_samples(
            &labels.label,
            labels.width,
            labels.boxes[robot],
            robot as u32,
            cands.ids[robot],
            &cands.params,
            &self.pod,
            out,
        );
        Ok(())
    }

    fn sense(&mut self, list: &SweepList, beta: f32) -> Result<()> {
        // each sweep's cells in parallel (each writes its own list)
        let mut lists = std::mem::take(&mut self.lists);
        sensing::sweep_lists(self.grid.width, list, &mut lists);
        let done = self.sense_listed(list, &lists, beta);
        self.lists = lists;
        done
    }

    fn sense_listed(&mut self, list: &SweepList, cells: &[Vec<u32>], beta: f32) -> Result<()> {
        super::check_cell_lists(list, cells)?;
        let n = self.pod.len();
        // The seen cells by mass block (a counting sort), so that each block's cells are
        // decayed and the block re-summed by one thread, in the block's own memory. The
        // counting pass also refuses a cell off the grid, before anything changes.
        let nb = self.blocks.len();
        let start = &mut self.block_start;
        start.clear();
        start.resize(nb + 1, 0);
        for &i in cells.iter().flatten() {
            if i as usize >= n {
                return Err(Error::Usage(format!(
                    "sense_listed: cell {i} outside the {n} cells of the grid"
                )));
            }
            start[i as usize / MASS_BLOCK + 1] += 1;
        }
        for b in 0..nb {
            start[b + 1] += start[b];
        }
        let cursor = &mut self.cursor;
        cursor.clear();
        cursor.extend_from_slice(&start[..nb]);
        let by_block = &mut self.by_block;
        by_block.resize(start[nb] as usize, 0);
        for &i in cells.iter().flatten() {
            let c = &mut cursor[i as usize / MASS_BLOCK];
            by_block[*c as usize] = i;
            *c += 1;
        }
        let (start, by_block) = (&self.block_start, &self.by_block);
        let one_block = |b: usize, pod: &mut [f32], sum: &mut f32| {
            let mine = &by_block[start[b] as usize..start[b + 1] as usize];
            if mine.is_empty() {
                return;
            }
            let lo = b * MASS_BLOCK;
            // k(c): the sweeps that saw cell c (each lists a cell once)
            let mut k = [0u32; MASS_BLOCK];
            for &i in mine {
                k[i as usize - lo] += 1;
            }
            for &i in mine {
                let j = i as usize - lo;
                if k[j] > 0 {
                    pod[j] = sensing::decay(pod[j], beta, k[j]);
                    k[j] = 0;
                }
            }
            *sum = sensing::block_sum(pod);
        };
        if by_block.len() < PARALLEL_CELLS {
            // few cells: the blocks they fall in, on this thread
            for b in 0..nb {
                if start[b + 1] > start[b] {
                    let pod = &mut self.pod[b * MASS_BLOCK..((b + 1) * MASS_BLOCK).min(n)];
                    one_block(b, pod, &mut self.blocks[b]);
                }
            }
        } else {
            self.pod
                .par_chunks_mut(MASS_BLOCK)
                .zip(self.blocks.par_iter_mut())
                .enumerate()
                .with_min_len(BLOCKS_PER_TASK)
                .for_each(|(b, (pod, sum))| one_block(b, pod, sum));
        }
        Ok(())
    }

    fn prepare_motion(&mut self, rates: &MotionRates) -> Result<()> {
        if (rates.width, rates.height) != (self.grid.width, self.grid.height) {
            return Err(crate::Error::Usage(format!(
                "motion rates for a {} x {} grid, but the backend holds {} x {}",
                rates.width, rates.height, self.grid.width, self.grid.height
            )));
        }
        self.motion = Some(rates.clone());
        self.scratch = vec![0.0; self.pod.len()];
        Ok(())
    }

    fn advance(&mut self, step: MotionStep) -> Result<()> {
        let rates = self
            .motion
            .as_ref()
            .ok_or_else(|| crate::Error::Usage("advance before prepare_motion".into()))?;
        if step.substeps == 0 {
            return Ok(());
        }
        let w = self.grid.width;
        for _ in 0..step.substeps {
            match &rates.layout {
                RateLayout::Uniform { rates, open } => {
                    motion::advance_uniform(w, *rates, open, step.dt, &self.pod, &mut self.scratch)
                }
                RateLayout::Field { rates } => {
                    motion::advance_field(w, rates, step.dt, &self.pod, &mut self.scratch)
                }
            }
            std::mem::swap(&mut self.pod, &mut self.scratch);
        }
        self.stale = true;
        Ok(())
    }

    fn mass_blocks(&mut self, out: &mut Vec<f32>) -> Result<()> {
        if self.stale {
            self.resum_all();
            self.stale = false;
        }
        out.clear();
        out.extend_from_slice(&self.blocks);
        Ok(())
    }

    fn read_pod(&mut self, out: &mut Vec<f32>) -> Result<()> {
        out.clear();
        out.extend_from_slice(&self.pod);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensing::{radius2_fixed, SweepList};

    /// Both ways [`Backend::sense_listed`] decays (one thread below [`PARALLEL_CELLS`] seen
    /// cells, all threads above) give what the GPU's loop structure gives: `scatter` (every
    /// cell of every sweep's box) and `apply`, then the block sums of the whole map.
    #[test]
    fn sensing_on_one_thread_and_on_all_equals_scatter_and_apply() {
        let (w, h) = (300, 200);
        let grid = Grid::new(w, h);
        let pod: Vec<f32> = (0..w * h).map(|i| 1.0 + (i % 97) as f32 * 0.25).collect();
        for sweeps in [3usize, 400] {
            let mut list = SweepList::default();
            for k in 0..sweeps {
                let (x, y) = ((k * 37 % w) as f64 + 0.3, (k * 53 % h) as f64 + 0.6);
                let path = [[x, y], [(x + 9.5).min(w as f64), (y + 4.25).min(h as f64)]];
                list.push(path, radius2_fixed(1.0 + (k % 4) as f64), w, h);
            }
            let mut b = CpuBackend::new();
            b.prepare(&grid, &pod, sweeps, 8, 8).unwrap();
            b.sense(&list, 0.3).unwrap();
            let (mut got, mut blocks) = (Vec::new(), Vec::new());
            b.read_pod(&mut got).unwrap();
            b.mass_blocks(&mut blocks).unwrap();
            let (mut expect, mut counts, mut touched) = (pod.clone(), vec![0; w * h], Vec::new());
            sensing::scatter(w, &list.sweeps, &list.points, &mut counts, &mut touched);
            let seen: usize = counts.iter().map(|&k| k as usize).sum();
            assert_eq!(seen >= PARALLEL_CELLS, sweeps > 3, "{seen} cells seen");
            sensing::apply(&mut expect, &mut counts, &mut touched, 0.3);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&expect), "{sweeps} sweeps: map");
            let sums: Vec<f32> = expect.chunks(MASS_BLOCK).map(sensing::block_sum).collect();
            assert_eq!(bits(&blocks), bits(&sums), "{sweeps} sweeps: block sums");
        }
    }
}
