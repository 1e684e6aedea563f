//! Validation of a built [`Scenario`], one check per table (`[grid]`, `[pod]`, `[search]` with
//! the per-robot values of `[robots]`, `[[failures]]`, `[pod.motion]`, the start positions), in
//! the order [`Scenario::validate`] runs them. Every scenario passes here, read from a file
//! ([`Scenario::parse`] calls it last) or built in code ([`crate::Simulation::new`] calls it):
//! the bounds of the parameters live in [`crate::params`]. Errors name the file (`<scenario>` for one built in code), the
//! field in TOML dotted form and the value.

use super::input::num;
use super::{Scenario, SearchParams, MAX_DIFFUSION, MAX_DRIFT_SPEED, MAX_POD_MASS, MAX_ROBOTS};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::motion::MotionModel;
use std::path::{Path, PathBuf};

impl Scenario {
    /// Checks every value; errors name the file, the field and the value.
    pub fn validate(&self) -> Result<()> {
        self.validate_with(true)
    }

    /// [`Scenario::validate`], with `require_mass = false` accepting a map without mass on a
    /// free cell: a resumed run's map, which may have been searched down to nothing.
    pub(crate) fn validate_with(&self, require_mass: bool) -> Result<()> {
        let file = self
            .source
            .clone()
            .unwrap_or_else(|| PathBuf::from("<scenario>"));
        self.validate_grid(&file)?;
        self.validate_pod(&file, require_mass)?;
        self.validate_search(&file)?;
        self.validate_failures(&file)?;
        self.validate_cuts(&file)?;
        if let Some(m) = &self.motion {
            check_motion(&file, m, &self.grid, &self.params)?;
        }
        self.validate_positions(&file)
    }

    /// The grid: its size and obstacle mask.
    fn validate_grid(&self, file: &Path) -> Result<()> {
        let g = &self.grid;
        if g.width == 0
            || g.height == 0
            || g.width > crate::grid::MAX_SIDE
            || g.height > crate::grid::MAX_SIDE
        {
            return Err(Error::invalid(
                file,
                "grid",
                format!(
                    "size {} x {} outside 1..={}",
                    g.width,
                    g.height,
                    crate::grid::MAX_SIDE
                ),
            ));
        }
        if g.blocked.len() != g.cells() {
            return Err(Error::invalid(
                file,
                "grid",
                "obstacle mask size does not match width x height",
            ));
        }
        Ok(())
    }

    /// The POD map: its size, its values, a total the `f32` sums can hold, and (when
    /// `require_mass`) some mass on a free cell to search for.
    fn validate_pod(&self, file: &Path, require_mass: bool) -> Result<()> {
        let g = &self.grid;
        let inv = |msg: String| Err(Error::invalid(file, "pod", msg));
        if self.pod.len() != g.cells() {
            return inv(format!(
                "{} values for a {} x {} grid",
                self.pod.len(),
                g.width,
                g.height
            ));
        }
        if let Some((i, v)) = self
            .pod
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
        {
            return inv(format!(
                "value {} at [{}, {}] is negative or not finite",
                num32(*v),
                i / g.width,
                i % g.width
            ));
        }
        // the remaining-mass reduction adds cells in f32 (the same tree on every backend): keep
        // every partial sum finite, so the detected fraction is never NaN
        let total: f64 = self.pod.iter().map(|&v| v as f64).sum();
        if total > MAX_POD_MASS {
            return inv(format!(
                "the map's total {total:e} exceeds {MAX_POD_MASS:e} (sums in f32 would overflow); only relative values matter: scale the map down"
            ));
        }
        let mass = self
            .pod
            .iter()
            .zip(&g.blocked)
            .any(|(&v, &b)| !b && v > 0.0);
        if require_mass && !mass {
            return inv(
                "the map has no probability mass on free cells (values below about 1.2e-38, the \
                 smallest normal float32, count as 0): nothing to search"
                    .into(),
            );
        }
        Ok(())
    }

    /// The `[search]` values and the per-robot values of `[robots]`, each in the bounds of
    /// [`crate::params::SEARCH_PARAMS`], and the number of robots.
    fn validate_search(&self, file: &Path) -> Result<()> {
        crate::params::check(&self.params).map_err(|e| e.in_file(file))?;
        if self.robots.len() as u64 > MAX_ROBOTS {
            return Err(Error::invalid(
                file,
                "robots",
                format!(
                    "{} is more than the {MAX_ROBOTS} allowed",
                    self.robots.len()
                ),
            ));
        }
        if self.robots.is_empty() {
            return Err(Error::invalid(
                file,
                "robots",
                "at least one robot is needed",
            ));
        }
        crate::params::check_team(&self.team, self.robots.len()).map_err(|e| e.in_file(file))
    }

    /// The `[[comm_cuts]]`: a start at or after 0, an end after it, existing robots.
    fn validate_cuts(&self, file: &Path) -> Result<()> {
        let n = self.robots.len();
        for (k, c) in self.comm_cuts.iter().enumerate() {
            let bad = |field: &str, message: String| {
                Err(Error::invalid(
                    file,
                    format!("comm_cuts[{k}].{field}"),
                    message,
                ))
            };
            if !(c.start.is_finite() && c.start >= 0.0) {
                return bad(
                    "start",
                    format!("{} must be a finite search time >= 0", c.start),
                );
            }
            if c.end.is_nan() || c.end <= c.start {
                return bad(
                    "end",
                    format!("{} must be after start ({})", c.end, c.start),
                );
            }
            if c.robots.is_empty() {
                return bad(
                    "robots",
                    "empty: name the robots on one side of the cut".into(),
                );
            }
            if let Some(r) = c.robots.iter().find(|&&r| r as usize >= n) {
                return bad(
                    "robots",
                    format!("robot {r} does not exist: the scenario has {n} robots"),
                );
            }
        }
        Ok(())
    }

    /// The `[[failures]]`: existing robots, each failing once, and at least one left.
    fn validate_failures(&self, file: &Path) -> Result<()> {
        let n = self.robots.len();
        let mut failed = std::collections::HashSet::new();
        for (k, fl) in self.failures.iter().enumerate() {
            if fl.robot as usize >= n {
                return Err(Error::invalid(
                    file,
                    format!("failures[{k}].robot"),
                    format!(
                        "robot {} does not exist: the scenario has {n} robots (0..={})",
                        fl.robot,
                        n.saturating_sub(1)
                    ),
                ));
            }
            if !failed.insert(fl.robot) {
                return Err(Error::invalid(
                    file,
                    format!("failures[{k}].robot"),
                    format!("robot {} fails twice", fl.robot),
                ));
            }
        }
        if n > 0 && failed.len() == n {
            return Err(Error::invalid(
                file,
                "failures",
                format!("all {n} robots fail; at least one must keep searching"),
            ));
        }
        Ok(())
    }

    /// The robots' start positions: on the grid, in free cells, one robot per cell.
    fn validate_positions(&self, file: &Path) -> Result<()> {
        let g = &self.grid;
        let mut cells = std::collections::HashMap::new();
        for (i, r) in self.robots.iter().enumerate() {
            let field = format!("robots.positions[{i}]");
            let at = format!("({}, {})", num(r[0]), num(r[1]));
            let Some((row, col)) = g
                .cell_of(r[0], r[1])
                .filter(|_| r[0].is_finite() && r[1].is_finite())
            else {
                return Err(Error::invalid(
                    file,
                    field,
                    format!("{at} is outside the {} x {} grid", g.width, g.height),
                ));
            };
            if !g.is_free(row, col) {
                return Err(Error::invalid(
                    file,
                    field,
                    format!("{at} is inside an obstacle (cell row {row}, col {col})"),
                ));
            }
            if let Some(j) = cells.insert((row, col), i) {
                return Err(Error::invalid(
                    file,
                    field,
                    format!(
                        "{at} shares cell (row {row}, col {col}) with robot {j}; robots need \
                         distinct cells"
                    ),
                ));
            }
        }
        Ok(())
    }
}

pub(super) fn check_diffusion(file: &Path, d: f64) -> Result<()> {
    if !(0.0..=MAX_DIFFUSION).contains(&d) {
        return Err(Error::invalid(
            file,
            "pod.motion.diffusion",
            format!(
                "must be in [0, {MAX_DIFFUSION}] cells^2 per time unit, got {}",
                num(d)
            ),
        ));
    }
    Ok(())
}

pub(super) fn check_drift(file: &Path, v: [f64; 2]) -> Result<()> {
    if let Some(x) = v
        .iter()
        .find(|x| !(0.0..=MAX_DRIFT_SPEED).contains(&x.abs()))
    {
        return Err(Error::invalid(
            file,
            "pod.motion.drift",
            format!(
                "components must be finite, of magnitude at most {MAX_DRIFT_SPEED} cells per time unit, got {}",
                num(*x)
            ),
        ));
    }
    Ok(())
}

pub(super) fn check_field(file: &Path, field: &[[f32; 2]], w: usize) -> Result<()> {
    let bad = field.iter().enumerate().find_map(|(i, v)| {
        (0..2)
            .find(|&k| !(0.0..=MAX_DRIFT_SPEED).contains(&(v[k] as f64).abs()))
            .map(|k| (i, k, v[k]))
    });
    if let Some((i, k, v)) = bad {
        return Err(Error::invalid(
            file,
            "pod.motion.field",
            format!(
                "value {} at [{}, {}, {k}] is not finite or of magnitude above {MAX_DRIFT_SPEED} cells per time unit",
                num(v as f64),
                i / w,
                i % w
            ),
        ));
    }
    Ok(())
}

/// Checks a motion model built in code (values, the field's size) and that the longest
/// iteration the control law can take ([`SearchParams::max_control_steps`] x `dt`) needs at
/// most [`crate::motion::MAX_SUBSTEPS`] sub-steps.
fn check_motion(file: &Path, m: &MotionModel, grid: &Grid, p: &SearchParams) -> Result<()> {
    check_diffusion(file, m.diffusion)?;
    check_drift(file, m.drift)?;
    if let Some(f) = &m.field {
        let at = m.field_file.as_deref().unwrap_or(file);
        if f.len() != grid.cells() {
            return Err(Error::invalid(
                at,
                "pod.motion.field",
                format!("{} velocities for {} cells", f.len(), grid.cells()),
            ));
        }
        if m.drift != [0.0, 0.0] {
            return Err(Error::invalid(
                file,
                "pod.motion",
                "give either `drift` (uniform) or `field` (per cell), not both",
            ));
        }
        check_field(at, f, grid.width)?;
    }
    if p.max_control_steps > 0 {
        let longest = p.max_control_steps as f64 * p.dt;
        crate::motion::MotionRates::new(grid, m)
            .substeps(longest)
            .map_err(|e| Error::invalid(file, "pod.motion", e.to_string()))?;
    }
    Ok(())
}

/// A `float32` value for a message, with bounded width: [`num`]'s rule on `f32`'s shortest
/// form (so `3.4e38`, not 39 digits, and `0.1`, not the digits of its `f64` widening).
fn num32(v: f32) -> String {
    if v != 0.0 && v.is_finite() && (v.abs() >= 1e6 || v.abs() < 1e-3) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}
