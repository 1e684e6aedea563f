// The motion model: one sub-step of drift and diffusion of the POD map is `flux` then
// `transport`. CPU twin: src/motion.rs (`flux`, `transport`, `cell_update`). Needs the shared
// constants (CELL_GROUP, MOTION_TILE, MOTION_FLUSH_BITS, FACE_E/W/S/N: src/shaders.rs).
//
// Exactness: `flux` only multiplies, `transport` only adds and subtracts values it loaded, in
// one fixed association order. No product feeds an addition in any kernel, so no compiler can
// contract one into a fused multiply-add, and every operation is a single correctly rounded
// f32 operation (Vulkan: OpFMul, OpFAdd, OpFSub). Values below 2^-125 are flushed to zero
// (GPUs may flush subnormals; this makes every adapter agree with the CPU).

// Layout: `MotionParams` in src/backend/gpu/motion.rs.
struct Params {
    width: u32,
    height: u32,
    dt: f32,
    groups_x: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
// Per cell, the outward rate of each face (components FACE_E, FACE_W, FACE_S, FACE_N; zero on
// closed faces). Resident.
@group(0) @binding(1) var<storage, read> rates: array<vec4<f32>>;
// The POD map, shared with sensing.wgsl (resident).
@group(0) @binding(2) var<storage, read_write> pod: array<f32>;
// Per cell, what it sends through each face in this sub-step.
@group(0) @binding(3) var<storage, read_write> fluxes: array<vec4<f32>>;

fn flush4(v: vec4<f32>) -> vec4<f32> {
    return select(v, vec4<f32>(0.0), v < vec4<f32>(bitcast<f32>(MOTION_FLUSH_BITS)));
}

fn flush(x: f32) -> f32 {
    return select(x, 0.0, x < bitcast<f32>(MOTION_FLUSH_BITS));
}

// f[c][d] = flush(m[c] * flush(rate[c][d] * dt)): products only.
@compute @workgroup_size(CELL_GROUP)
fn flux(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let cell = (wg.y * params.groups_x + wg.x) * CELL_GROUP + lid;
    if (cell >= params.width * params.height) {
        return;
    }
    let a = flush4(rates[cell] * vec4<f32>(params.dt));
    fluxes[cell] = flush4(vec4<f32>(pod[cell]) * a);
}

// The fluxes of a tile and its one-cell halo (zero outside the grid).
var<workgroup> tile: array<vec4<f32>, (MOTION_TILE + 2u) * (MOTION_TILE + 2u)>;

// One workgroup per MOTION_TILE x MOTION_TILE tile: load the tile's and the halo's fluxes, then
// m' = (((flush(m - (((fE + fW) + fS) + fN)) + east.W) + west.E) + south.N) + north.S.
@compute @workgroup_size(MOTION_TILE, MOTION_TILE)
fn transport(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(local_invocation_index) li: u32,
) {
    let side = MOTION_TILE + 2u;
    let c0 = i32(wg.x * MOTION_TILE) - 1;
    let r0 = i32(wg.y * MOTION_TILE) - 1;
    for (var k = li; k < side * side; k += MOTION_TILE * MOTION_TILE) {
        let r = r0 + i32(k / side);
        let c = c0 + i32(k % side);
        var f = vec4<f32>(0.0);
        if (r >= 0 && c >= 0 && r < i32(params.height) && c < i32(params.width)) {
            f = fluxes[u32(r) * params.width + u32(c)];
        }
        tile[k] = f;
    }
    workgroupBarrier();
    let col = wg.x * MOTION_TILE + lid.x;
    let row = wg.y * MOTION_TILE + lid.y;
    if (col >= params.width || row >= params.height) {
        return;
    }
    let cell = row * params.width + col;
    let h = (lid.y + 1u) * side + lid.x + 1u;
    let own = tile[h];
    let sent = ((own[FACE_E] + own[FACE_W]) + own[FACE_S]) + own[FACE_N];
    let kept = flush(pod[cell] - sent);
    // what the east neighbour sends west, the west one east, the south one north, the north
    // one south
    pod[cell] = (((kept + tile[h + 1u][FACE_W]) + tile[h - 1u][FACE_E]) + tile[h + side][FACE_N])
        + tile[h - side][FACE_S];
}
