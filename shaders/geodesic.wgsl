// Geodesic partition and region distances by Jacobi relaxation. CPU twin: src/geodesic.rs
// (`geodesic_labels`, `region_distances`: a level-synchronous breadth-first search; both reach
// the one fixed point). Needs the shared constants (TILE, ROBOT_GROUP, UNREACHED, OBSTACLE,
// NOBODY: src/shaders.rs).
//
// Every relax pass reads one buffer pair (src_dist, src_label) and writes the other
// (dst_dist, dst_label), so no workgroup reads a cell another one is writing. A workgroup
// loads its TILE x TILE tile and a one-cell halo into workgroup memory and relaxes the tile
// to local convergence:
//   partition: (d, l)(c) = min(own, min over free 4-neighbours n of (d(n) + 1, l(n)))
//   region:    d(c) = min(own, min over 4-neighbours n with l(n) = l(c) of d(n) + 1)
// (labels read-only), then writes it out and sets changed[0] when any cell moved. The host
// repeats passes, swapping the pairs, until one changes nothing: then both pairs hold the
// answer.

// Layout: `GeodesicParams` in src/backend/gpu/geodesic.rs.
struct Params {
    width: u32,
    height: u32,
    n_homes: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> blocked: array<u32>;
@group(0) @binding(2) var<storage, read> homes: array<u32>;
@group(0) @binding(3) var<storage, read> src_dist: array<u32>;
@group(0) @binding(4) var<storage, read> src_label: array<i32>;
@group(0) @binding(5) var<storage, read_write> dst_dist: array<u32>;
@group(0) @binding(6) var<storage, read_write> dst_label: array<i32>;
@group(0) @binding(7) var<storage, read_write> changed: array<atomic<u32>>;
@group(0) @binding(8) var<storage, read_write> boxes: array<atomic<u32>>;

var<workgroup> t_dist: array<u32, (TILE + 2u) * (TILE + 2u)>;
var<workgroup> t_label: array<i32, (TILE + 2u) * (TILE + 2u)>;
var<workgroup> t_any: atomic<u32>;
var<workgroup> t_go: u32;

fn is_blocked(cell: u32) -> bool {
    return ((blocked[cell >> 5u] >> (cell & 31u)) & 1u) != 0u;
}

// Partition start: every free cell unreached and NOBODY's, obstacles OBSTACLE.
@compute @workgroup_size(TILE, TILE)
fn init_partition(@builtin(global_invocation_id) g: vec3<u32>) {
    if (g.x >= params.width || g.y >= params.height) {
        return;
    }
    let cell = g.y * params.width + g.x;
    dst_dist[cell] = UNREACHED;
    dst_label[cell] = select(NOBODY, OBSTACLE, is_blocked(cell));
}

// Each robot's home: 0 steps, its own.
@compute @workgroup_size(ROBOT_GROUP)
fn seed_partition(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = g.x;
    if (i >= params.n_homes) {
        return;
    }
    dst_dist[homes[i]] = 0u;
    dst_label[homes[i]] = i32(i);
}

// Region start: every cell unreached.
@compute @workgroup_size(TILE, TILE)
fn init_region(@builtin(global_invocation_id) g: vec3<u32>) {
    if (g.x >= params.width || g.y >= params.height) {
        return;
    }
    dst_dist[g.y * params.width + g.x] = UNREACHED;
}

// Each robot's home, when it carries the robot's label (src_label: the resident labels).
@compute @workgroup_size(ROBOT_GROUP)
fn seed_region(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = g.x;
    if (i >= params.n_homes) {
        return;
    }
    if (src_label[homes[i]] == i32(i)) {
        dst_dist[homes[i]] = 0u;
    }
}

// Loads the tile of workgroup `wg` and its one-cell halo (outside the grid: unreached
// obstacles).
fn load_tile(wg: vec3<u32>, lid: u32) {
    let side = TILE + 2u;
    let c0 = i32(wg.x * TILE) - 1;
    let r0 = i32(wg.y * TILE) - 1;
    let w = i32(params.width);
    let h = i32(params.height);
    for (var k = lid; k < side * side; k += TILE * TILE) {
        let c = c0 + i32(k % side);
        let r = r0 + i32(k / side);
        var d = UNREACHED;
        var l = OBSTACLE;
        if (c >= 0 && c < w && r >= 0 && r < h) {
            let cell = u32(r * w + c);
            d = src_dist[cell];
            l = src_label[cell];
        }
        t_dist[k] = d;
        t_label[k] = l;
    }
}

// One thread's candidate from its four neighbours at halo index `me`: `(d, l, better)`.
fn best_neighbour(me: u32, d0: u32, l0: i32, region: bool) -> vec3<i32> {
    var d = d0;
    var l = l0;
    var better = 0;
    let side = TILE + 2u;
    var nbs = array<u32, 4>(me - side, me + side, me - 1u, me + 1u);
    for (var k = 0u; k < 4u; k++) {
        let nd = t_dist[nbs[k]];
        if (nd == UNREACHED) {
            continue;
        }
        let nl = t_label[nbs[k]];
        if (region) {
            if (nl == l0 && nd + 1u < d) {
                d = nd + 1u;
                better = 1;
            }
        } else if (nd + 1u < d || (nd + 1u == d && nl < l)) {
            d = nd + 1u;
            l = nl;
            better = 1;
        }
    }
    return vec3<i32>(bitcast<i32>(d), l, better);
}

// Relaxes the workgroup's tile to local convergence and writes it to the dst pair.
fn relax(wg: vec3<u32>, lid: u32, lxy: vec3<u32>, region: bool) {
    load_tile(wg, lid);
    if (lid == 0u) {
        atomicStore(&t_any, 0u);
    }
    let c = wg.x * TILE + lxy.x;
    let r = wg.y * TILE + lxy.y;
    let inside = c < params.width && r < params.height;
    let me = (lxy.y + 1u) * (TILE + 2u) + lxy.x + 1u;
    workgroupBarrier();
    let own = t_label[me];
    // partition: every free cell (obstacles keep OBSTACLE); region: the owned cells
    let live = inside && ((region && own >= 0) || (!region && own != OBSTACLE));
    var moved = false;
    loop {
        var cand = vec3<i32>(0, 0, 0);
        if (live) {
            cand = best_neighbour(me, t_dist[me], t_label[me], region);
        }
        workgroupBarrier();
        if (cand.z != 0) {
            t_dist[me] = bitcast<u32>(cand.x);
            t_label[me] = cand.y;
            moved = true;
            atomicStore(&t_any, 1u);
        }
        workgroupBarrier();
        if (lid == 0u) {
            t_go = atomicLoad(&t_any);
            atomicStore(&t_any, 0u);
        }
        if (workgroupUniformLoad(&t_go) == 0u) {
            break;
        }
    }
    if (inside) {
        let cell = r * params.width + c;
        dst_dist[cell] = t_dist[me];
        if (!region) {
            dst_label[cell] = t_label[me];
        }
        if (moved) {
            atomicStore(&changed[0], 1u);
        }
    }
}

@compute @workgroup_size(TILE, TILE)
fn relax_partition(@builtin(workgroup_id) wg: vec3<u32>,
                   @builtin(local_invocation_index) lid: u32,
                   @builtin(local_invocation_id) lxy: vec3<u32>) {
    relax(wg, lid, lxy, false);
}

@compute @workgroup_size(TILE, TILE)
fn relax_region(@builtin(workgroup_id) wg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32,
                @builtin(local_invocation_id) lxy: vec3<u32>) {
    relax(wg, lid, lxy, true);
}

// Per-robot bounding boxes of the final labels (src_label): only the cells at the end of a
// run of their label along a row or a column touch the global box.
@compute @workgroup_size(TILE, TILE)
fn partition_boxes(@builtin(global_invocation_id) g: vec3<u32>) {
    let c = g.x;
    let r = g.y;
    let w = params.width;
    if (c >= w || r >= params.height) {
        return;
    }
    let cell = r * w + c;
    let l = src_label[cell];
    if (l < 0 || u32(l) >= params.n_homes) {
        return;
    }
    let b = u32(l) * 4u;
    if (r == 0u || src_label[cell - w] != l) {
        atomicMin(&boxes[b + 0u], r);
    }
    if (c == 0u || src_label[cell - 1u] != l) {
        atomicMin(&boxes[b + 1u], c);
    }
    if (r + 1u == params.height || src_label[cell + w] != l) {
        atomicMax(&boxes[b + 2u], r);
    }
    if (c + 1u == w || src_label[cell + 1u] != l) {
        atomicMax(&boxes[b + 3u], c);
    }
}
