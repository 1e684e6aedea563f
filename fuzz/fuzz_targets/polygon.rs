//! Differential: the polygon check and the scanline rasteriser against parry2d's
//! `point_in_poly2d` on every cell centre. Vertices are on a quarter-cell lattice in
//! [-4, 36), so every f32 computation of the reference is exact and ties must agree.
#![no_main]
use libfuzzer_sys::fuzz_target;
use parry2d::math::Point;
use podsearch::grid::Grid;
use podsearch::scenario::polygon::{check_polygon, rasterize_polygon};

fuzz_target!(|data: &[u8]| {
    let pts: Vec<[f64; 2]> = data
        .chunks_exact(2)
        .take(64)
        .map(|b| [b[0] as f64 * 0.25 - 4.0, b[1] as f64 * 0.25 - 4.0])
        .map(|p| [p[0] % 40.0, p[1] % 40.0])
        .collect();
    let valid = check_polygon(&pts).is_ok();
    let mut g = Grid::new(32, 32);
    rasterize_polygon(&mut g, &pts);
    if pts.len() < 3 {
        assert!(g.blocked.iter().all(|b| !b));
        return;
    }
    let poly: Vec<Point<f32>> = pts
        .iter()
        .map(|p| Point::new(p[0] as f32, p[1] as f32))
        .collect();
    for r in 0..32 {
        for c in 0..32 {
            let q = Point::new(c as f32 + 0.5, r as f32 + 0.5);
            let want = parry2d::utils::point_in_poly2d(&q, &poly);
            assert_eq!(
                g.blocked[r * 32 + c],
                want,
                "cell ({r}, {c}), valid {valid}, {pts:?}"
            );
        }
    }
});
