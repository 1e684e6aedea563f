//! Search strategies: the paper's algorithm ([`Strategy::VoronoiMc`]) and the baselines it is
//! compared against (`podsearch compare`). Every strategy drives its robots with the same
//! control law ([`crate::control`]) on a navigation function ([`crate::navfn`]) over the
//! region it searches, senses the same way ([`crate::sensing`]) and is deterministic per seed.
//!
//! | strategy | goal of robot `i` each iteration | region it moves in |
//! |---|---|---|
//! | [`Strategy::VoronoiMc`] | the best reachable Monte Carlo sample of `M` over `D_i` (paper) | `D_i` |
//! | [`Strategy::VoronoiArgmax`] | the exact maximum of `M` over `D_i` (ties: lowest cell index) | `D_i` |
//! | [`Strategy::Lawnmower`] | the next waypoint (`2R` apart) of a boustrophedon sweep, lanes `2R` apart, of its initial cell | its initial `D_i` |
//! | [`Strategy::Lloyd`] | the free cell of `D_i` nearest the `M`-weighted centroid of `D_i` | `D_i` |
//! | [`Strategy::Greedy`] | the reachable cell of highest `M` in the whole free space | free space |
//! | [`Strategy::Random`] | a uniformly random reachable free cell | free space |

use std::fmt;
use std::str::FromStr;

/// How the robots choose their goals.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// The paper's algorithm: Voronoi partition, Monte Carlo goal, navigation function.
    #[default]
    VoronoiMc,
    /// The same partition and navigation; the goal is the exact maximum of `M` over `D_i`.
    VoronoiArgmax,
    /// Exhaustive sweep: each robot mows its own initial Voronoi cell, lanes `2R` apart.
    Lawnmower,
    /// Gradient-type coverage (Cortes et al.): toward the `M`-weighted centroid of `D_i`.
    Lloyd,
    /// No partition: every robot heads for the reachable cell of highest `M`.
    Greedy,
    /// No partition: random reachable goals in free space.
    Random,
}

impl Strategy {
    /// Every strategy, in the order `compare` lists them.
    pub const ALL: [Strategy; 6] = [
        Strategy::VoronoiMc,
        Strategy::VoronoiArgmax,
        Strategy::Lawnmower,
        Strategy::Lloyd,
        Strategy::Greedy,
        Strategy::Random,
    ];

    /// The command-line name (`voronoi-mc`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Strategy::VoronoiMc => "voronoi-mc",
            Strategy::VoronoiArgmax => "voronoi-argmax",
            Strategy::Lawnmower => "lawnmower",
            Strategy::Lloyd => "lloyd",
            Strategy::Greedy => "greedy",
            Strategy::Random => "random",
        }
    }

    /// True when each robot stays in its own Voronoi cell (so robots never share a cell).
    pub fn is_partitioned(self) -> bool {
        !matches!(self, Strategy::Greedy | Strategy::Random)
    }
}

impl fmt::Display for Strategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Strategy {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Strategy::ALL
            .into_iter()
            .find(|x| x.name() == s.trim())
            .ok_or_else(|| {
                let names: Vec<&str> = Strategy::ALL.iter().map(|x| x.name()).collect();
                format!("unknown strategy {s:?} (one of: {})", names.join(", "))
            })
    }
}

use crate::grid::Grid;
use crate::rng::{below, philox4x32_10, seed_key, stream};
use crate::voronoi::{CellBox, LabelField, OBSTACLE};

/// The cells of label `me` inside `bx`, row-major.
fn own_cells(labels: &LabelField, me: usize, bx: CellBox) -> Vec<u32> {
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

/// [`Strategy::VoronoiArgmax`]: the cells of `D_me` from the highest `M` down (ties: lowest
/// cell index first).
pub fn argmax_order(labels: &LabelField, me: usize, pod: &[f32]) -> Vec<u32> {
    let mut cells = own_cells(labels, me, labels.boxes[me]);
    sort_by_mass(&mut cells, pod);
    cells
}

/// Sorts cells by `M` descending, ties by cell index ascending.
fn sort_by_mass(cells: &mut [u32], pod: &[f32]) {
    cells.sort_unstable_by(|&a, &b| pod[b as usize].total_cmp(&pod[a as usize]).then(a.cmp(&b)));
}

/// The `M`-weighted centroid `(x, y)` of the cells of `D_me` (cell centres; the unweighted
/// centroid when `D_me` holds no mass).
pub fn weighted_centroid(labels: &LabelField, me: usize, pod: &[f32]) -> [f64; 2] {
    centroid_of(&own_cells(labels, me, labels.boxes[me]), labels.width, pod)
}

/// The centroid of `cells` (row-major on a grid `w` wide) weighted by `pod`, or with weight 1
/// each when they hold no mass.
fn centroid_of(cells: &[u32], w: usize, pod: &[f32]) -> [f64; 2] {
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

/// [`Strategy::Lloyd`]: the cells of `D_me` nearest first to its `M`-weighted centroid (ties:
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

/// [`Strategy::Lawnmower`]: the boustrophedon waypoints of `D_me` for a sensor of radius
/// `radius`: lanes are rows `2R` apart (at least one row) starting `R` below the top of the
/// region's box, the last row added when the lanes would leave it unswept; lanes alternate
/// direction (left to right first) and along each lane every run of consecutive own cells
/// gives waypoints `max(1, floor(2R))` cells apart from its first cell to its last (so that a
/// robot that senses only where it stops, [`crate::sensing::SensingMode::AtGoal`], still
/// covers the lane).
pub fn lawnmower_waypoints(labels: &LabelField, me: usize, radius: f64) -> Vec<u32> {
    let bx = labels.boxes[me];
    let mut out = Vec::new();
    if bx.is_empty() {
        return out;
    }
    let w = labels.width;
    let spacing = (2.0 * radius).max(1.0);
    let stride = spacing.floor() as usize;
    let mut rows = Vec::new();
    let height = (bx.r1 - bx.r0 + 1) as f64;
    let mut y = radius.min(height - 0.5).max(0.5);
    while y < height {
        let r = bx.r0 as usize + y.floor() as usize;
        if rows.last() != Some(&r) {
            rows.push(r);
        }
        y += spacing;
    }
    let last = bx.r1 as usize;
    if (rows.last().copied().unwrap_or(0) as f64 + 0.5 + radius) < (last + 1) as f64
        && rows.last() != Some(&last)
    {
        rows.push(last);
    }
    for (k, &r) in rows.iter().enumerate() {
        let mut runs: Vec<(usize, usize)> = Vec::new();
        let mut start: Option<usize> = None;
        for c in bx.c0 as usize..=bx.c1 as usize + 1 {
            let own = c <= bx.c1 as usize && labels.label[r * w + c] == me as i32;
            match (own, start) {
                (true, None) => start = Some(c),
                (false, Some(s)) => {
                    runs.push((s, c - 1));
                    start = None;
                }
                _ => {}
            }
        }
        let reverse = k % 2 == 1;
        if reverse {
            runs.reverse();
        }
        for (a, b) in runs {
            let mut cols: Vec<usize> = (a..=b).step_by(stride).collect();
            if cols.last() != Some(&b) {
                cols.push(b);
            }
            if reverse {
                cols.reverse();
            }
            out.extend(cols.into_iter().map(|c| (r * w + c) as u32));
        }
    }
    out
}

/// The free space as one region (label 0 for every free cell, one box over the grid): what
/// [`Strategy::Greedy`] and [`Strategy::Random`] navigate in.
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

/// The free cells of `grid`, row-major: the candidates of [`Strategy::Greedy`] and
/// [`Strategy::Random`].
pub fn free_cells(grid: &Grid) -> Vec<u32> {
    (0..grid.cells() as u32)
        .filter(|&c| !grid.blocked[c as usize])
        .collect()
}

/// [`Strategy::Greedy`]: the `free` cells ([`free_cells`]) from the highest `M` down (ties:
/// lowest index).
pub fn greedy_order(free: &[u32], pod: &[f32]) -> Vec<u32> {
    let mut cells = free.to_vec();
    sort_by_mass(&mut cells, pod);
    cells
}

/// Draws per robot and iteration that [`Strategy::Random`] tries before it gives up (the robot
/// then stays for the iteration).
pub const RANDOM_TRIES: u32 = 64;

/// [`Strategy::Random`]: [`RANDOM_TRIES`] uniformly random free cells for robot `id` in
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
