//! Writes the current field of `large-scenarios/drift-den312d.toml`: a smooth gyre over a
//! MovingAI map that follows its walls, as a float32 `(H, W, 2)` `.npy` of `[vx, vy]` per cell
//! (cells per time unit), deterministically (no random numbers).
//!
//! ```sh
//! cargo run --release --example make_current -- large-scenarios/maps/den312d.map \
//!     large-scenarios/currents/den312d-gyre.npy 0.5
//! ```
//!
//! The flow is the curl of a stream function `psi = h(d) sin(pi x / W) sin(pi y / H)`, where
//! `d` is the (chamfer) distance to the nearest wall or the border and `h(d) = 1 - exp(-d / 2.5)`
//! makes `psi` vanish on every wall: the streamlines wrap around the obstacles, so the water
//! circulates through the rooms and along the walls instead of running into them. Velocities
//! are central differences of `psi` (`vx = d psi / d y`, `vy = -d psi / d x`), zero in
//! obstacles, scaled so that the fastest cell moves at the given speed (default 0.5).

use podsearch::scenario::maps::read_movingai;
use std::path::PathBuf;

fn main() -> podsearch::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let map = PathBuf::from(
        args.first()
            .map_or("large-scenarios/maps/den312d.map", |s| s),
    );
    let out = PathBuf::from(
        args.get(1)
            .map_or("large-scenarios/currents/den312d-gyre.npy", |s| s),
    );
    let speed: f64 = args.get(2).map_or(0.5, |s| s.parse().expect("a speed"));
    let grid = read_movingai(&map)?;
    let (w, h) = (grid.width, grid.height);
    // two-pass 3-4 chamfer distance to the nearest blocked cell or the border (in cells)
    let big = i64::MAX / 4;
    let mut d: Vec<i64> = grid
        .blocked
        .iter()
        .map(|&b| if b { 0 } else { big })
        .collect();
    let at = |d: &Vec<i64>, r: i64, c: i64| -> i64 {
        if r < 0 || c < 0 || r >= h as i64 || c >= w as i64 {
            0
        } else {
            d[r as usize * w + c as usize]
        }
    };
    for r in 0..h as i64 {
        for c in 0..w as i64 {
            let i = r as usize * w + c as usize;
            let v = [
                at(&d, r, c - 1) + 3,
                at(&d, r - 1, c) + 3,
                at(&d, r - 1, c - 1) + 4,
                at(&d, r - 1, c + 1) + 4,
            ];
            d[i] = d[i].min(*v.iter().min().expect("four"));
        }
    }
    for r in (0..h as i64).rev() {
        for c in (0..w as i64).rev() {
            let i = r as usize * w + c as usize;
            let v = [
                at(&d, r, c + 1) + 3,
                at(&d, r + 1, c) + 3,
                at(&d, r + 1, c + 1) + 4,
                at(&d, r + 1, c - 1) + 4,
            ];
            d[i] = d[i].min(*v.iter().min().expect("four"));
        }
    }
    let pi = std::f64::consts::PI;
    let psi: Vec<f64> = (0..w * h)
        .map(|i| {
            if grid.blocked[i] {
                return 0.0;
            }
            let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
            let dist = d[i] as f64 / 3.0;
            (1.0 - (-dist / 2.5).exp()) * (pi * x / w as f64).sin() * (pi * y / h as f64).sin()
        })
        .collect();
    let p = |r: i64, c: i64| -> f64 {
        if r < 0 || c < 0 || r >= h as i64 || c >= w as i64 {
            0.0
        } else {
            psi[r as usize * w + c as usize]
        }
    };
    let mut v: Vec<[f64; 2]> = (0..w * h)
        .map(|i| {
            if grid.blocked[i] {
                return [0.0, 0.0];
            }
            let (r, c) = ((i / w) as i64, (i % w) as i64);
            [
                0.5 * (p(r + 1, c) - p(r - 1, c)),
                -0.5 * (p(r, c + 1) - p(r, c - 1)),
            ]
        })
        .collect();
    let fastest = v
        .iter()
        .map(|u| (u[0] * u[0] + u[1] * u[1]).sqrt())
        .fold(0.0, f64::max);
    for u in &mut v {
        u[0] *= speed / fastest;
        u[1] *= speed / fastest;
    }
    let data: Vec<f32> = v.iter().flat_map(|u| [u[0] as f32, u[1] as f32]).collect();
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(|e| podsearch::Error::io(dir, e))?;
    }
    podsearch::cli::write_npy(&out, &[h, w, 2], &data)?;
    println!(
        "{}: {h} x {w} x 2 float32, fastest cell {speed} cells per time unit",
        out.display()
    );
    Ok(())
}
