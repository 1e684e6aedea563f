// Stage 6: sensing decay, and the per-block sums of the map. CPU twin: src/sensing.rs
// (`scatter`, `apply`, `block_sum`).

struct Params {
    width: u32,
    height: u32,
    n_positions: u32,
    radius2: u32,
    reach: i32,
    beta: f32,
    groups_x: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> positions: array<vec2<i32>>;
@group(0) @binding(2) var<storage, read_write> counts: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read_write> pod: array<f32>;
@group(0) @binding(4) var<storage, read_write> blocks: array<f32>;

// One workgroup per position: count a hit on every cell centre within R (integer test).
@compute @workgroup_size(64)
fn scatter(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let i = wg.y * params.groups_x + wg.x;
    if (i >= params.n_positions) {
        return;
    }
    let p = positions[i];
    let pc = p.x >> 8u;
    let pr = p.y >> 8u;
    let c_lo = max(pc - params.reach, 0);
    let c_hi = min(pc + params.reach, i32(params.width) - 1);
    let r_lo = max(pr - params.reach, 0);
    let r_hi = min(pr + params.reach, i32(params.height) - 1);
    let bw = c_hi - c_lo + 1;
    let n = bw * (r_hi - r_lo + 1);
    for (var k = i32(lid); k < n; k += 64) {
        let r = r_lo + k / bw;
        let c = c_lo + k % bw;
        let dx = c * 256 + 128 - p.x;
        let dy = r * 256 + 128 - p.y;
        let d2 = u32(dx * dx) + u32(dy * dy);
        if (d2 <= params.radius2) {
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

@compute @workgroup_size(256)
fn apply(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let cell = (wg.y * params.groups_x + wg.x) * 256u + lid;
    if (cell >= params.width * params.height) {
        return;
    }
    let k = atomicLoad(&counts[cell]);
    if (k > 0u) {
        pod[cell] = decay(pod[cell], params.beta, k);
        atomicStore(&counts[cell], 0u);
    }
}

var<workgroup> part: array<f32, 256>;

// The sum of each block of 256 cells, as the same pairwise tree the CPU uses.
@compute @workgroup_size(256)
fn block_sums(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let block = wg.y * params.groups_x + wg.x;
    let cell = block * 256u + lid;
    let total = params.width * params.height;
    var v = 0.0;
    if (cell < total) {
        v = pod[cell];
    }
    part[lid] = v;
    workgroupBarrier();
    for (var stride = 128u; stride > 0u; stride >>= 1u) {
        if (lid < stride) {
            part[lid] = part[lid] + part[lid + stride];
        }
        workgroupBarrier();
    }
    if (lid == 0u && block * 256u < total) {
        blocks[block] = part[0];
    }
}
