//! The grid, its obstacles, and the coordinate convention used everywhere.
//!
//! # Coordinates
//! * `x` is the column, `y` is the row; both are in cells.
//! * Cell `(row r, col c)` covers `[c, c+1) x [r, r+1)`; its centre is `(c + 0.5, r + 0.5)`.
//! * Arrays are row-major `[row, col]`; row 0 is the first line of a MovingAI map and the
//!   first row of a ROS map image (the top of the picture).
//! * Corner vertex `(col c, row r)` is the point `(c, r)`; the navigation function lives on the
//!   `(H+1) x (W+1)` corner vertices.
//!
//! # Fixed-point sites
//! The per-cell stages (Voronoi labels and sensing) compare squared distances between robot
//! positions and cell centres. To make the CPU and every GPU compute the *same* answer (no
//! fused multiply-add, no rounding differences), those comparisons are done in integers: a
//! position is rounded to the nearest 1/[`FIXED_SCALE`] of a cell ([`to_fixed`]) and a cell
//! centre is exactly `(256 c + 128, 256 r + 128)` in the same units. The robot itself keeps
//! its full `f64` position for control; only the partition and the sensor footprint use the
//! rounded site (an error of at most 1/512 cell).

/// Fixed-point units per cell used by the integer distance tests.
pub const FIXED_SCALE: f64 = 256.0;

/// Largest grid side accepted (the fixed-point arithmetic needs `256 * side < 2^31`).
pub const MAX_SIDE: usize = 1 << 16;

/// The centre `(x, y)` of the cell with row-major index `cell` on a grid `width` wide.
#[inline]
pub fn cell_centre(cell: usize, width: usize) -> [f64; 2] {
    [(cell % width) as f64 + 0.5, (cell / width) as f64 + 0.5]
}

/// A rectangular grid of square cells, some of them blocked.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Grid {
    /// Number of columns.
    pub width: usize,
    /// Number of rows.
    pub height: usize,
    /// `blocked[r * width + c]` is true where the cell is an obstacle.
    pub blocked: Vec<bool>,
}

impl Grid {
    /// An obstacle-free grid.
    pub fn new(width: usize, height: usize) -> Self {
        Grid {
            width,
            height,
            blocked: vec![false; width * height],
        }
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.width * self.height
    }

    /// Row-major index of cell `(r, c)`.
    #[inline]
    pub fn index(&self, r: usize, c: usize) -> usize {
        r * self.width + c
    }

    /// True where cell `(r, c)` is free.
    #[inline]
    pub fn is_free(&self, r: usize, c: usize) -> bool {
        !self.blocked[r * self.width + c]
    }

    /// The cell `(row, col)` that contains the point `(x, y)`, if it lies on the grid.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let (c, r) = (x.floor() as usize, y.floor() as usize);
        (c < self.width && r < self.height).then_some((r, c))
    }

    /// Number of free cells.
    pub fn free_cells(&self) -> usize {
        self.blocked.iter().filter(|b| !**b).count()
    }
}

/// `x.floor()` without a library call for the non-negative coordinates used here (baseline
/// x86-64 has no rounding instruction, so `f64::floor` is a function call; truncation is one
/// instruction and equals the floor for `x >= 0`).
#[inline(always)]
pub(crate) fn floor(x: f64) -> f64 {
    if (0.0..9.0e15).contains(&x) {
        (x as i64) as f64
    } else {
        x.floor()
    }
}

/// `x.round()` (halves away from zero) by `floor`.
#[inline(always)]
pub fn round(x: f64) -> f64 {
    if x >= 0.0 {
        let f = floor(x);
        if x - f >= 0.5 {
            f + 1.0
        } else {
            f
        }
    } else {
        x.round()
    }
}

/// Rounds a position (in cells) to the fixed-point site used by labels and sensing.
#[inline]
pub fn to_fixed(p: [f64; 2]) -> [i32; 2] {
    [
        round(p[0] * FIXED_SCALE) as i32,
        round(p[1] * FIXED_SCALE) as i32,
    ]
}

/// Fixed-point coordinate of the centre of column (or row) `i`.
#[inline]
pub fn centre_fixed(i: usize) -> i64 {
    (i as i64) * 256 + 128
}
