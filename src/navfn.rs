//! Stage 4: the navigation function of Ogren & Leonard (2005), shared by every backend.
//!
//! For robot `i` with goal vertex `g`:
//! 1. The graph has a vertex at every corner of every cell of `D_i` and an edge along every
//!    side of every cell of `D_i` (so vertices and edges inside obstacles, or inside other
//!    robots' cells, are absent; sides on the boundary of `D_i` are kept).
//! 2. `f(v)` is the length of the shortest path from `g` to `v` in that graph.
//! 3. Every cell is split into two triangles by the diagonal through its highest corner, and `f`
//!    is linear inside each triangle (so its gradient is constant per triangle).
//!
//! **Uniform edge weights.** Every edge has length one, so the shortest paths are a
//! breadth-first search: `O(V)` with a plain FIFO queue instead of Dijkstra's `O(V log V)` heap.
//! The grid graph is bipartite, so the values at the two ends of an edge always differ by
//! exactly one; within a cell the corners are `v, v+1, v+2, v+1` (one lowest and one highest
//! corner, opposite: the cell is one plane) or `v, v+1, v, v+1` (a saddle: the diagonal through
//! the two highest corners is a ridge). Each triangle's gradient is therefore `(+-1, +-1)`, and
//! the gradient along any edge is `+-1`: a robot sliding along the boundary of `D_i` always
//! has a way down (used by [`crate::control`]).
//!
//! **Early stop.** The robot only descends, so a cell it can enter has all its corners within
//! 2 of `f(p)` or below; the search from the goal can stop a little past the level at which it
//! has reached all four corners of the robot's cell ([`Stop::Robot`]). Vertices it did not
//! reach keep [`UNREACHED`]. [`Stop::Never`] computes the whole field (for figures and the CLI).
//!
//! A [`NavField`] lives on the robot's box (its cells' bounding box) and its memory is reused
//! from one iteration to the next.

use crate::voronoi::{CellBox, LabelField};

/// True when vertex `(col, row)` is a corner of a cell of robot `robot`'s region `D_robot` in
/// `labels` (a valid goal vertex for it).
pub fn is_region_corner(labels: &LabelField, robot: usize, vertex: (usize, usize)) -> bool {
    let (w, h) = (labels.width as isize, labels.height as isize);
    let (c, r) = (vertex.0 as isize, vertex.1 as isize);
    [(r - 1, c - 1), (r - 1, c), (r, c - 1), (r, c)]
        .iter()
        .any(|&(rr, cc)| {
            rr >= 0
                && cc >= 0
                && rr < h
                && cc < w
                && labels.label[(rr * w + cc) as usize] == robot as i32
        })
}

/// Value of a vertex the search did not reach.
pub const UNREACHED: u32 = u32::MAX;

/// When the breadth-first search may stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// Search the whole connected component of the goal.
    Never,
    /// Stop once the field is known wherever the robot in this cell (row, col) can go.
    Robot(usize, usize),
}

/// The navigation function of one robot over the corner vertices of its box.
#[derive(Clone, Debug, Default)]
pub struct NavField {
    /// First cell row of the box.
    pub r0: usize,
    /// First cell column of the box.
    pub c0: usize,
    /// Cell rows of the box.
    pub rows: usize,
    /// Cell columns of the box.
    pub cols: usize,
    /// Goal vertex `(col, row)` in grid coordinates.
    pub goal: (usize, usize),
    /// Shortest-path length per vertex, `rows + 1` rows of [`NavField::vertex_cols`] entries
    /// (the `cols + 1` vertices of the row, then one that no search reaches), row-major.
    pub dist: Vec<u32>,
    /// Cells of `D_i`, with a one-cell border: `(rows + 2) x (cols + 2)`.
    own: Vec<u8>,
    /// BFS queue; after a search it holds every vertex it reached.
    queue: Vec<u32>,
    /// Vertices known to be in a component without the robot; empty until the first
    /// [`NavField::mark_dead`] of the box (most boxes never need it).
    dead: Vec<u8>,
}

/// What a search found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Outcome {
    /// The four corners of the robot's cell were reached (the goal is reachable).
    pub reached_robot: bool,
    /// Vertices reached.
    pub visited: usize,
}

impl NavField {
    /// Prepares the field for robot `robot`'s cells in `labels`, within `bx`.
    pub fn prepare(&mut self, labels: &LabelField, robot: usize, bx: CellBox) {
        self.r0 = bx.r0 as usize;
        self.c0 = bx.c0 as usize;
        self.rows = bx.rows();
        self.cols = bx.cols();
        let (vr, vc) = (self.rows + 1, self.vertex_cols());
        // `dist` is UNREACHED except at the last search's vertices (its queue): undo those
        // when they are few against the new box, else fill the box afresh (one sequential
        // pass, cheaper than scattered writes to memory an iteration has gone cold)
        if self.queue.len() * 4 < vr * vc {
            self.reset();
        } else {
            self.queue.clear();
            self.dist.clear();
        }
        self.dist.resize(vr * vc, UNREACHED);
        self.dead.clear();
        let ow = self.cols + 2;
        self.own.clear();
        self.own.resize((self.rows + 2) * ow, 0);
        let w = labels.width;
        for i in 0..self.rows {
            let row = &labels.label[(self.r0 + i) * w + self.c0..][..self.cols];
            let dst = &mut self.own[(i + 1) * ow + 1..][..self.cols];
            for (d, &l) in dst.iter_mut().zip(row) {
                *d = (l == robot as i32) as u8;
            }
        }
    }

    /// The row stride of [`NavField::dist`]: the `cols + 1` vertices of a row and one more,
    /// never reached, so that vertex `(a, b)` and the padded cell bitmap entry of the cell
    /// up-left of it share one index (the search needs no division and no bounds tests).
    #[inline]
    pub fn vertex_cols(&self) -> usize {
        self.cols + 2
    }

    /// True where local cell `(i, j)` (may be -1 or one past the end) is in `D_i`.
    #[inline(always)]
    pub fn own(&self, i: isize, j: isize) -> bool {
        self.own[((i + 1) as usize) * (self.cols + 2) + (j + 1) as usize] != 0
    }

    /// The value at grid vertex `(col, row)`, if the vertex is in the box and was reached.
    pub fn value(&self, col: usize, row: usize) -> Option<u32> {
        if col < self.c0 || row < self.r0 || col > self.c0 + self.cols || row > self.r0 + self.rows
        {
            return None;
        }
        let d = self.dist[(row - self.r0) * self.vertex_cols() + (col - self.c0)];
        (d != UNREACHED).then_some(d)
    }

    /// Clears the values a previous search set (cost: the vertices it reached).
    pub fn reset(&mut self) {
        for &v in &self.queue {
            self.dist[v as usize] = UNREACHED;
        }
        self.queue.clear();
    }

    /// True when grid vertex `(col, row)` is known to be cut off from the robot (false for a
    /// vertex outside the box).
    pub fn is_dead(&self, col: usize, row: usize) -> bool {
        let v = (row - self.r0) * self.vertex_cols() + (col - self.c0);
        self.dead.get(v).is_some_and(|&d| d != 0)
    }

    /// Marks everything the last search reached as cut off from the robot.
    pub fn mark_dead(&mut self) {
        if self.dead.is_empty() {
            self.dead.resize(self.dist.len(), 0);
        }
        for &v in &self.queue {
            self.dead[v as usize] = 1;
        }
    }

    /// Breadth-first search from grid vertex `goal = (col, row)` (which must be a corner of a
    /// cell of `D_i`). Sets [`NavField::dist`]; see [`Stop`] for how far it goes.
    pub fn search(&mut self, goal: (usize, usize), stop: Stop) -> Outcome {
        self.reset();
        self.goal = goal;
        let vc = self.vertex_cols();
        let g = (goal.1 - self.r0) * vc + (goal.0 - self.c0);
        let targets: [usize; 4] = match stop {
            Stop::Robot(r, c) => {
                let (i, j) = (r - self.r0, c - self.c0);
                let v = i * vc + j;
                [v, v + 1, v + vc, v + vc + 1]
            }
            Stop::Never => [usize::MAX; 4],
        };
        let mut found = 0;
        let mut limit = u32::MAX;
        self.dist[g] = 0;
        self.queue.push(g as u32);
        if targets.contains(&g) {
            found += targets.iter().filter(|&&t| t == g).count();
        }
        let mut head = 0;
        let ow = vc;
        let own = std::mem::take(&mut self.own);
        while head < self.queue.len() {
            let v = self.queue[head] as usize;
            head += 1;
            let d = self.dist[v];
            if d > limit {
                break;
            }
            // The four cells around vertex v, from the padded bitmap (whose index for the cell
            // up-left of v is v: the same stride): up-left, up-right, down-left, down-right.
            // An edge exists when one of the two cells beside it is in D_i: left = ul | dl,
            // right = ur | dr, up = ul | ur, down = dl | dr. On the box's border the cells
            // outside are the bitmap's zero padding, so no edge leaves the box.
            let (ul, ur) = (own[v] != 0, own[v + 1] != 0);
            let (dl, dr) = (own[v + ow] != 0, own[v + ow + 1] != 0);
            let nb = [
                if ul || dl { v - 1 } else { usize::MAX },
                if ur || dr { v + 1 } else { usize::MAX },
                if ul || ur { v - vc } else { usize::MAX },
                if dl || dr { v + vc } else { usize::MAX },
            ];
            for u in nb {
                if u != usize::MAX && self.dist[u] == UNREACHED {
                    self.dist[u] = d + 1;
                    self.queue.push(u as u32);
                    if found < 4 && targets.contains(&u) {
                        found += 1;
                        if found == 4 {
                            // The last corner reached is the highest, Lmax = d + 1. Expanding
                            // levels up to Lmax + 1 sets every vertex up to Lmax + 2, the most
                            // a cell the robot can enter needs (module docs).
                            limit = d + 1 + 1;
                        }
                    }
                }
            }
        }
        self.own = own;
        Outcome {
            reached_robot: found == 4,
            visited: self.queue.len(),
        }
    }

    /// The four corner values `[f00, f01, f10, f11]` of local cell `(i, j)` (row offset first:
    /// `f01` is the top-right corner), if the cell is in `D_i` and all four were reached.
    #[inline]
    pub fn corners(&self, i: isize, j: isize) -> Option<[f64; 4]> {
        if i < 0 || j < 0 || i >= self.rows as isize || j >= self.cols as isize || !self.own(i, j) {
            return None;
        }
        let vc = self.vertex_cols();
        let v = i as usize * vc + j as usize;
        let d = [
            self.dist[v],
            self.dist[v + 1],
            self.dist[v + vc],
            self.dist[v + vc + 1],
        ];
        if d.contains(&UNREACHED) {
            return None;
        }
        Some(d.map(|x| x as f64))
    }

    /// The navigation function at grid point `(x, y)`: linear interpolation in the triangle
    /// of the cell that holds it (`None` outside `D_i` or where the field is not known).
    pub fn interpolate(&self, x: f64, y: f64) -> Option<f64> {
        let (lx, ly) = (x - self.c0 as f64, y - self.r0 as f64);
        if !(lx >= 0.0 && ly >= 0.0 && lx <= self.cols as f64 && ly <= self.rows as f64) {
            return None;
        }
        let (i, j, f) = cells_at(ly, self.rows)
            .flat_map(|i| cells_at(lx, self.cols).map(move |j| (i, j)))
            .find_map(|(i, j)| self.corners(i, j).map(|f| (i, j, f)))?;
        let tri = triangles(i, j, &f);
        let (u, v) = (lx - j as f64, ly - i as f64);
        let t = if split_main_diagonal(&f) {
            if u >= v {
                &tri[0]
            } else {
                &tri[1]
            }
        } else if u + v <= 1.0 {
            &tri[0]
        } else {
            &tri[1]
        };
        Some(t.value + t.grad[0] * (lx - t.p[0][0]) + t.grad[1] * (ly - t.p[0][1]))
    }

    /// The field as a full `(H + 1) x (W + 1)` array over the grid's corner vertices, `+inf`
    /// where a vertex is not in the robot's graph or was not reached.
    pub fn to_grid(&self, width: usize, height: usize) -> Vec<f32> {
        let mut out = vec![f32::INFINITY; (width + 1) * (height + 1)];
        let vc = self.vertex_cols();
        for a in 0..=self.rows {
            for b in 0..=self.cols {
                let d = self.dist[a * vc + b];
                if d != UNREACHED {
                    out[(self.r0 + a) * (width + 1) + self.c0 + b] = d as f32;
                }
            }
        }
        out
    }
}

/// The cells (indices along one axis, `0..n`) whose closed interval `[i, i + 1]` holds `x`:
/// one, or two when `x` is an integer between two cells.
pub fn cells_at(x: f64, n: usize) -> impl Iterator<Item = isize> {
    let fl = crate::grid::floor(x);
    let f = fl as isize;
    let lo = if x == fl { f - 1 } else { f };
    (lo.max(0)..=f.min(n as isize - 1)).filter(move |_| n > 0)
}

/// True when the diagonal through the highest corner is the `f00`-`f11` one.
#[inline]
pub fn split_main_diagonal(f: &[f64; 4]) -> bool {
    let m = f.iter().cloned().fold(f64::MIN, f64::max);
    f[0] == m || f[3] == m
}

/// One triangle of a cell: its vertices (local field coordinates `(x, y)`), the value at the
/// first vertex and the constant gradient.
#[derive(Clone, Copy, Debug)]
pub struct Triangle {
    /// Vertices `(x, y)`.
    pub p: [[f64; 2]; 3],
    /// `f` at `p[0]`.
    pub value: f64,
    /// `(df/dx, df/dy)`.
    pub grad: [f64; 2],
}

fn triangle(p: [[f64; 2]; 3], f: [f64; 3]) -> Triangle {
    let e1 = [p[1][0] - p[0][0], p[1][1] - p[0][1]];
    let e2 = [p[2][0] - p[0][0], p[2][1] - p[0][1]];
    let (d1, d2) = (f[1] - f[0], f[2] - f[0]);
    let det = e1[0] * e2[1] - e1[1] * e2[0];
    Triangle {
        p,
        value: f[0],
        grad: [
            (d1 * e2[1] - d2 * e1[1]) / det,
            (d2 * e1[0] - d1 * e2[0]) / det,
        ],
    }
}

/// The two triangles of local cell `(i, j)` with corner values `f`, split through the highest
/// corner. For the `f00-f11` split the first triangle is the one with `u >= v` (upper right in
/// array orientation); for the other split the first is the one with `u + v <= 1`.
pub fn triangles(i: isize, j: isize, f: &[f64; 4]) -> [Triangle; 2] {
    let (x, y) = (j as f64, i as f64);
    let p00 = [x, y];
    let p01 = [x + 1.0, y];
    let p10 = [x, y + 1.0];
    let p11 = [x + 1.0, y + 1.0];
    if split_main_diagonal(f) {
        [
            triangle([p00, p01, p11], [f[0], f[1], f[3]]),
            triangle([p00, p10, p11], [f[0], f[2], f[3]]),
        ]
    } else {
        [
            triangle([p00, p01, p10], [f[0], f[1], f[2]]),
            triangle([p01, p10, p11], [f[1], f[2], f[3]]),
        ]
    }
}

/// The corner of cell `cell` (row-major index) nearest to `p`, as a vertex `(col, row)`;
/// ties go to the lowest `(row, col)`.
pub fn nearest_corner(cell: usize, width: usize, p: [f64; 2]) -> (usize, usize) {
    let (r, c) = (cell / width, cell % width);
    let mut best = (f64::INFINITY, (c, r));
    for (dr, dc) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
        let (vr, vc) = (r + dr, c + dc);
        let d = (vc as f64 - p[0]).powi(2) + (vr as f64 - p[1]).powi(2);
        if d < best.0 {
            best = (d, (vc, vr));
        }
    }
    best.1
}
