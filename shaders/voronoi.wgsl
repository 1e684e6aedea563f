// Stage 1: exact Voronoi labels, one 16 x 16 tile per workgroup. CPU twin: src/voronoi.rs
// (`label_tile`, `rect_candidates`, `apply_homes`). Needs rng.wgsl (64-bit helpers) and the
// shared constants (TILE, CAND_MAX = TILE * TILE, ROBOT_GROUP, FIXED_ONE/HALF: src/shaders.rs).
//
// 1. The workgroup finds the smallest "largest squared distance" of any robot to the tile's
//    cell centres, then keeps the robots whose smallest distance to the tile is within it.
// 2. Each thread takes one cell: the exact argmin of (squared distance, robot index) over them.
// 3. Per-robot bounding boxes: workgroup atomics per candidate, then one global atomic each.

// Layout: `VoronoiParams` in src/backend/gpu/voronoi.rs.
struct Params {
    width: u32,
    height: u32,
    n_sites: u32,
    _pad: u32,
}


@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> sites: array<vec2<i32>>;
@group(0) @binding(2) var<storage, read> blocked: array<u32>;
@group(0) @binding(3) var<storage, read_write> labels: array<i32>;
@group(0) @binding(4) var<storage, read_write> boxes: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read> homes: array<u32>;

var<workgroup> red: array<vec2<u32>, TILE * TILE>;
var<workgroup> cand: array<u32, CAND_MAX>;
var<workgroup> n_cand: atomic<u32>;
var<workgroup> overflow: atomic<u32>;
var<workgroup> box_lo_r: array<atomic<u32>, CAND_MAX>;
var<workgroup> box_lo_c: array<atomic<u32>, CAND_MAX>;
var<workgroup> box_hi_r: array<atomic<u32>, CAND_MAX>;
var<workgroup> box_hi_c: array<atomic<u32>, CAND_MAX>;

fn centre(i: u32) -> i32 {
    return i32(i) * FIXED_ONE + FIXED_HALF;
}

// (near, far) fixed-point distance of s to the interval of centres [centre(lo), centre(hi)].
fn axis(lo: u32, hi: u32, s: i32) -> vec2<i32> {
    let a = centre(lo);
    let b = centre(hi);
    var near = 0;
    if (s < a) {
        near = a - s;
    } else if (s > b) {
        near = s - b;
    }
    let far = max(abs(s - a), abs(s - b));
    return vec2<i32>(near, far);
}

fn is_blocked(cell: u32) -> bool {
    return ((blocked[cell >> 5u] >> (cell & 31u)) & 1u) != 0u;
}

@compute @workgroup_size(TILE, TILE)
fn label_tile(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32,
              @builtin(local_invocation_id) lxy: vec3<u32>) {
    let tc0 = wg.x * TILE;
    let tr0 = wg.y * TILE;
    let tc1 = min(tc0 + TILE, params.width) - 1u;
    let tr1 = min(tr0 + TILE, params.height) - 1u;
    if (lid == 0u) {
        atomicStore(&n_cand, 0u);
        atomicStore(&overflow, 0u);
    }
    atomicStore(&box_lo_r[lid], 0xffffffffu);
    atomicStore(&box_lo_c[lid], 0xffffffffu);
    atomicStore(&box_hi_r[lid], 0u);
    atomicStore(&box_hi_c[lid], 0u);

    // 1a. bound = min over robots of the largest squared distance to the tile
    var best = vec2<u32>(0xffffffffu, 0xffffffffu);
    for (var s = lid; s < params.n_sites; s += TILE * TILE) {
        let p = sites[s];
        let ax = axis(tc0, tc1, p.x);
        let ay = axis(tr0, tr1, p.y);
        let far = add64(sq64(ax.y), sq64(ay.y));
        if (less64(far, best)) {
            best = far;
        }
    }
    red[lid] = best;
    workgroupBarrier();
    for (var stride = TILE * TILE / 2u; stride > 0u; stride >>= 1u) {
        if (lid < stride && less64(red[lid + stride], red[lid])) {
            red[lid] = red[lid + stride];
        }
        workgroupBarrier();
    }
    let bound = red[0];
    // 1b. candidates: smallest distance to the tile within the bound
    for (var s = lid; s < params.n_sites; s += TILE * TILE) {
        let p = sites[s];
        let ax = axis(tc0, tc1, p.x);
        let ay = axis(tr0, tr1, p.y);
        let near = add64(sq64(ax.x), sq64(ay.x));
        if (!less64(bound, near)) {
            let slot = atomicAdd(&n_cand, 1u);
            if (slot < CAND_MAX) {
                cand[slot] = s;
            } else {
                atomicStore(&overflow, 1u);
            }
        }
    }
    workgroupBarrier();
    let use_all = atomicLoad(&overflow) != 0u;
    let count = select(min(atomicLoad(&n_cand), CAND_MAX), params.n_sites, use_all);

    // 2. one cell per thread
    let c = tc0 + lxy.x;
    let r = tr0 + lxy.y;
    if (c < params.width && r < params.height) {
        let cell = r * params.width + c;
        if (is_blocked(cell)) {
            labels[cell] = -1;
        } else {
            var bd = vec2<u32>(0xffffffffu, 0xffffffffu);
            var bi = 0xffffffffu;
            var bslot = 0u;
            for (var k = 0u; k < count; k++) {
                let s = select(cand[k], k, use_all);
                let p = sites[s];
                let d = add64(sq64(centre(c) - p.x), sq64(centre(r) - p.y));
                if (less64(d, bd) || (d.x == bd.x && d.y == bd.y && s < bi)) {
                    bd = d;
                    bi = s;
                    bslot = k;
                }
            }
            labels[cell] = i32(bi);
            if (use_all) {
                atomicMin(&boxes[bi * 4u + 0u], r);
                atomicMin(&boxes[bi * 4u + 1u], c);
                atomicMax(&boxes[bi * 4u + 2u], r);
                atomicMax(&boxes[bi * 4u + 3u], c);
            } else {
                atomicMin(&box_lo_r[bslot], r);
                atomicMin(&box_lo_c[bslot], c);
                atomicMax(&box_hi_r[bslot], r);
                atomicMax(&box_hi_c[bslot], c);
            }
        }
    }
    workgroupBarrier();
    // 3. flush the tile's boxes
    if (!use_all && lid < count) {
        let lo_r = atomicLoad(&box_lo_r[lid]);
        if (lo_r != 0xffffffffu) {
            let s = cand[lid];
            atomicMin(&boxes[s * 4u + 0u], lo_r);
            atomicMin(&boxes[s * 4u + 1u], atomicLoad(&box_lo_c[lid]));
            atomicMax(&boxes[s * 4u + 2u], atomicLoad(&box_hi_r[lid]));
            atomicMax(&boxes[s * 4u + 3u], atomicLoad(&box_hi_c[lid]));
        }
    }
}

// Each robot keeps its home cell (after label_tile).
@compute @workgroup_size(ROBOT_GROUP)
fn apply_homes(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.n_sites) {
        return;
    }
    let cell = homes[i];
    labels[cell] = i32(i);
    let r = cell / params.width;
    let c = cell % params.width;
    atomicMin(&boxes[i * 4u + 0u], r);
    atomicMin(&boxes[i * 4u + 1u], c);
    atomicMax(&boxes[i * 4u + 2u], r);
    atomicMax(&boxes[i * 4u + 3u], c);
}
