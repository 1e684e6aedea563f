// Stage 6: sensing decay, and the per-block sums of the map. CPU twin: src/sensing.rs
// (`scatter`, `near_segment`, `apply`, `block_sum`). Needs rng.wgsl (64-bit helpers) and the
// shared constants (SWEEP_GROUP, CELL_GROUP, MASS_BLOCK, FIXED_ONE/HALF: src/shaders.rs).

// Layout: `SensingParams` in src/backend/gpu/sensing.rs.
struct Params {
    width: u32,
    height: u32,
    n_sweeps: u32,
    beta: f32,
    groups_x: u32,
    tiles_x: u32,
    _pad0: u32,
    _pad1: u32,
}

// The block_sum pass's own parameters. Layout: `MassParams` in src/backend/gpu/sensing.rs.
struct MassParams {
    cells: u32,
    groups_x: u32,
    _pad0: u32,
    _pad1: u32,
}

// One robot's sensing path: points[first .. first + count], squared radius, the box of cells
// [c0, c1] x [r0, r1] that can be within the radius. Layout: `sensing::Sweep`.
struct Sweep {
    first: u32,
    count: u32,
    radius2: u32,
    margin: i32,
    c0: i32,
    r0: i32,
    c1: i32,
    r1: i32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> sweeps: array<Sweep>;
@group(0) @binding(2) var<storage, read> points: array<vec2<i32>>;
@group(0) @binding(3) var<storage, read_write> counts: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> pod: array<f32>;
@group(0) @binding(5) var<storage, read_write> blocks: array<f32>;
@group(0) @binding(6) var<uniform> mass: MassParams;

// Is c within sqrt(r2) of the segment a b? Exact: the callers keep |b - a| <= MAX_SEGMENT per
// axis and c within the segment's box widened by the margin, so every product below fits.
fn near_segment(a: vec2<i32>, b: vec2<i32>, c: vec2<i32>, r2: u32) -> bool {
    let d = b - a;
    let w = c - a;
    let dot = w.x * d.x + w.y * d.y;
    if (dot <= 0) {
        return u32(w.x * w.x) + u32(w.y * w.y) <= r2;
    }
    let len2 = d.x * d.x + d.y * d.y;
    if (dot >= len2) {
        let u = c - b;
        return u32(u.x * u.x) + u32(u.y * u.y) <= r2;
    }
    let cross = u32(abs(w.x * d.y - w.y * d.x));
    // cross^2 <= r2 * len2
    return !less64(mulhilo(r2, u32(len2)), mulhilo(cross, cross));
}

fn in_segment_box(a: vec2<i32>, b: vec2<i32>, c: vec2<i32>, m: i32) -> bool {
    return all(c >= min(a, b) - vec2<i32>(m)) && all(c <= max(a, b) + vec2<i32>(m));
}

// Workgroup row y takes sweep y; its threads stride over the cells of the sweep's box and
// count a hit on each cell that one of the sweep's segments is within the radius of.
@compute @workgroup_size(SWEEP_GROUP)
fn scatter(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    if (wg.y >= params.n_sweeps) {
        return;
    }
    let s = sweeps[wg.y];
    if (s.c1 < s.c0 || s.r1 < s.r0) {
        return;
    }
    let bw = s.c1 - s.c0 + 1;
    let n = bw * (s.r1 - s.r0 + 1);
    let last = s.first + s.count - 1u;
    let segs = max(s.count, 2u) - 1u;
    for (var k = i32(wg.x * SWEEP_GROUP + lid); k < n; k += i32(params.tiles_x * SWEEP_GROUP)) {
        let r = s.r0 + k / bw;
        let c = s.c0 + k % bw;
        let q = vec2<i32>(c * FIXED_ONE + FIXED_HALF, r * FIXED_ONE + FIXED_HALF);
        var hit = false;
        for (var j = 0u; j < segs; j++) {
            let a = points[s.first + j];
            let b = points[min(s.first + j + 1u, last)];
            if (in_segment_box(a, b, q, s.margin) && near_segment(a, b, q, s.radius2)) {
                hit = true;
                break;
            }
        }
        if (hit) {
            atomicAdd(&counts[u32(r) * params.width + u32(c)], 1u);
        }
    }
}

// M = beta^k M, one product at a time, flushing results below the smallest normal to zero.
fn decay(v0: f32, beta: f32, k: u32) -> f32 {
    var v = v0;
    for (var j = 0u; j < k; j++) {
        v = v * beta;
        if (v < bitcast<f32>(0x00800000u)) {
            return 0.0;
        }
    }
    return v;
}

@compute @workgroup_size(CELL_GROUP)
fn apply(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let cell = (wg.y * params.groups_x + wg.x) * CELL_GROUP + lid;
    if (cell >= params.width * params.height) {
        return;
    }
    let k = atomicLoad(&counts[cell]);
    if (k > 0u) {
        pod[cell] = decay(pod[cell], params.beta, k);
        atomicStore(&counts[cell], 0u);
    }
}

var<workgroup> part: array<f32, MASS_BLOCK>;

// The sum of each block of MASS_BLOCK cells, as the same pairwise tree the CPU uses.
@compute @workgroup_size(MASS_BLOCK)
fn block_sum(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let block = wg.y * mass.groups_x + wg.x;
    let cell = block * MASS_BLOCK + lid;
    let total = mass.cells;
    var v = 0.0;
    if (cell < total) {
        v = pod[cell];
    }
    part[lid] = v;
    workgroupBarrier();
    for (var stride = MASS_BLOCK / 2u; stride > 0u; stride >>= 1u) {
        if (lid < stride) {
            part[lid] = part[lid] + part[lid + stride];
        }
        workgroupBarrier();
    }
    if (lid == 0u && block * MASS_BLOCK < total) {
        blocks[block] = part[0];
    }
}
