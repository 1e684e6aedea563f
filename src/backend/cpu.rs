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
    counts: Vec<u32>,
    blocks: Vec<f32>,
    dirty: Vec<u32>,
    block_dirty: Vec<bool>,
    lists: Vec<Vec<u32>>,
    touched: Vec<u32>,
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

impl CpuBackend {
    /// A CPU backend (allocates nothing until [`Backend::prepare`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// Re-sums the blocks listed in `dirty`, in parallel (each writes its own entry), and
    /// clears their dirty flags.
    fn resum_dirty(&mut self) {
        let pod = &self.pod;
        let sums: Vec<f32> = self
            .dirty
            .par_iter()
            .map(|&b| {
                let lo = b as usize * MASS_BLOCK;
                sensing::block_sum(&pod[lo..(lo + MASS_BLOCK).min(pod.len())])
            })
            .collect();
        for (&b, v) in self.dirty.iter().zip(sums) {
            self.blocks[b as usize] = v;
            self.block_dirty[b as usize] = false;
        }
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
        self.counts = vec![0; grid.cells()];
        let nb = grid.cells().div_ceil(MASS_BLOCK);
        self.blocks = vec![0.0; nb];
        self.block_dirty = vec![false; nb];
        self.dirty = (0..nb as u32).collect();
        self.resum_dirty();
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
        let w = self.grid.width;
        // each sweep's cells in parallel (each writes its own list), then the counts in order
        self.lists.resize_with(list.sweeps.len(), Vec::new);
        list.sweeps
            .par_iter()
            .zip(self.lists.par_iter_mut())
            .for_each_init(Vec::new, |seen, (s, out)| {
                sensing::sweep_cells(w, s, &list.points, seen, out)
            });
        self.touched.clear();
        for cells in &self.lists[..list.sweeps.len()] {
            for &i in cells {
                let c = &mut self.counts[i as usize];
                if *c == 0 {
                    self.touched.push(i);
                }
                *c += 1;
            }
        }
        sensing::apply(&mut self.pod, &mut self.counts, &mut self.touched, beta);
        self.dirty.clear();
        for &i in &self.touched {
            let b = i as usize / MASS_BLOCK;
            if !self.block_dirty[b] {
                self.block_dirty[b] = true;
                self.dirty.push(b as u32);
            }
        }
        self.resum_dirty();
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
            self.dirty.clear();
            self.dirty.extend(0..self.blocks.len() as u32);
            self.resum_dirty();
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
