// Rate goals: per robot, the cell of its region with the largest gain / (travel + overhead).
// CPU twin: src/rate.rs (`map_peak`, `Quantiser`, `denominator`, `rate_goals`), which holds
// the exact integer definition. Needs the shared constants (CELL_GROUP, UNREACHED,
// DIST_SCALE: src/shaders.rs).
//
// 1. map_peak: the largest bit pattern of the map without its sign bit (workgroup reduction, one atomicMax each).
// 2. rate_max: every owned cell with a finite distance: its gain by a plain loop over the
//    robot's disk (integer sums: any order gives the CPU's prefix-sum value), its key + 1
//    into `keys`, and an atomicMax of it into best[2 l].
// 3. rate_argmin: the cells whose key is their region's maximum: atomicMin of the cell index
//    into best[2 l + 1].

// Layout: `RateParams` in src/backend/gpu/rate.rs.
struct Params {
    width: u32,
    height: u32,
    n_robots: u32,
    bits: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> pod: array<u32>;
@group(0) @binding(2) var<storage, read> labels: array<i32>;
@group(0) @binding(3) var<storage, read> dist: array<u32>;
@group(0) @binding(4) var<storage, read> robots: array<vec2<u32>>;
@group(0) @binding(5) var<storage, read_write> peak: array<atomic<u32>>;
@group(0) @binding(6) var<storage, read_write> best: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read_write> keys: array<u32>;

var<workgroup> red: array<u32, CELL_GROUP>;

fn cell_of(wg: vec3<u32>, nw: vec3<u32>, lid: u32) -> u32 {
    return (wg.y * nw.x + wg.x) * CELL_GROUP + lid;
}

@compute @workgroup_size(CELL_GROUP)
fn map_peak(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let i = cell_of(wg, nw, lid);
    var m = 0u;
    if (i < params.width * params.height) {
        m = pod[i] & 0x7fffffffu; // -0.0 counts as 0
    }
    red[lid] = m;
    workgroupBarrier();
    for (var stride = CELL_GROUP / 2u; stride > 0u; stride >>= 1u) {
        if (lid < stride) {
            red[lid] = max(red[lid], red[lid + stride]);
        }
        workgroupBarrier();
    }
    if (lid == 0u && red[0] != 0u) {
        atomicMax(&peak[0], red[0]);
    }
}

// 2^s of the quantisation (src/rate.rs, `Quantiser::new`); unused when the peak is 0.
fn scale_of(m: u32) -> f32 {
    let e = i32(m >> 23u) - 127;
    let s = clamp(31 - i32(params.bits) - (e + 1), -126, 127);
    return bitcast<f32>(u32(s + 127) << 23u);
}

// q(x) of the bit pattern `bits`.
fn quantise(bits: u32, scale: f32) -> u32 {
    if (bits < 0x00800000u) {
        return 0u;
    }
    return u32(floor(bitcast<f32>(bits) * scale));
}

// dist * DIST_SCALE + max(overhead, 1), saturated.
fn denominator(d: u32, overhead: u32) -> u32 {
    let o = max(overhead, 1u);
    var a = 0xffffffffu;
    if (d <= 0xffffffffu / DIST_SCALE) {
        a = d * DIST_SCALE;
    }
    if (a > 0xffffffffu - o) {
        return 0xffffffffu;
    }
    return a + o;
}

// The disk sum of the quantised map around cell (r, c) for dx^2 + dy^2 <= k2.
fn gain(r: u32, c: u32, k2: u32, scale: f32) -> u32 {
    var reach = 0;
    while (u32((reach + 1) * (reach + 1)) <= k2) {
        reach += 1;
    }
    let w = i32(params.width);
    let h = i32(params.height);
    var g = 0u;
    for (var dy = -reach; dy <= reach; dy++) {
        let rr = i32(r) + dy;
        if (rr < 0 || rr >= h) {
            continue;
        }
        for (var dx = -reach; dx <= reach; dx++) {
            let cc = i32(c) + dx;
            if (cc < 0 || cc >= w || u32(dx * dx + dy * dy) > k2) {
                continue;
            }
            g += quantise(pod[u32(rr * w + cc)], scale);
        }
    }
    return g;
}

@compute @workgroup_size(CELL_GROUP)
fn rate_max(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let i = cell_of(wg, nw, lid);
    if (i >= params.width * params.height) {
        return;
    }
    keys[i] = 0u;
    let l = labels[i];
    let d = dist[i];
    if (l < 0 || u32(l) >= params.n_robots || d == UNREACHED) {
        return;
    }
    let rb = robots[u32(l)];
    let m = atomicLoad(&peak[0]);
    var g = 0u;
    if (m != 0u) {
        g = gain(i / params.width, i % params.width, rb.x, scale_of(m));
    }
    let kp1 = g / denominator(d, rb.y) + 1u;
    keys[i] = kp1;
    let slot = u32(l) * 2u;
    if (kp1 > atomicLoad(&best[slot])) {
        atomicMax(&best[slot], kp1);
    }
}

@compute @workgroup_size(CELL_GROUP)
fn rate_argmin(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let i = cell_of(wg, nw, lid);
    if (i >= params.width * params.height) {
        return;
    }
    let kp1 = keys[i];
    if (kp1 == 0u) {
        return;
    }
    let slot = u32(labels[i]) * 2u;
    if (kp1 == atomicLoad(&best[slot])) {
        atomicMin(&best[slot + 1u], i);
    }
}
