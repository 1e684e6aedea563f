// Stage 2: Monte Carlo samples of D_i and the best K of them. CPU twin: src/sampling.rs
// (`draw_samples`, `top_k`). Needs rng.wgsl and the shared constants (ROBOT_GROUP).

// Layout: `SamplingParams` in src/backend/gpu/sampling.rs.
struct Params {
    width: u32,
    n_robots: u32,
    samples: u32,
    attempts: u32,
    iteration: u32,
    seed_lo: u32,
    seed_hi: u32,
    k: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> labels: array<i32>;
@group(0) @binding(2) var<storage, read> boxes: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read> ids: array<u32>;
@group(0) @binding(4) var<storage, read> pod: array<f32>;
@group(0) @binding(5) var<storage, read_write> samples: array<vec2<u32>>;
@group(0) @binding(6) var<storage, read_write> top: array<vec2<u32>>;

// One thread per (sample = x, robot = y). A sample is (key, cell): key 0 is void, else the
// POD value's bits + 1.
@compute @workgroup_size(ROBOT_GROUP)
fn draw_samples(@builtin(global_invocation_id) gid: vec3<u32>) {
    let s = gid.x;
    let robot = gid.y;
    if (s >= params.samples || robot >= params.n_robots) {
        return;
    }
    let b = boxes[robot]; // (r0, c0, r1, c1)
    var out = vec2<u32>(0u, 0xffffffffu);
    if (b.x <= b.z) {
        let h = b.z - b.x + 1u;
        let w = b.w - b.y + 1u;
        let key = vec2<u32>(params.seed_lo, params.seed_hi);
        var r = vec4<u32>(0u);
        for (var attempt = 0u; attempt < params.attempts; attempt++) {
            // one Philox call serves two attempts: words x, y, then z, w
            var rc = r.z;
            var rr = r.w;
            if (attempt % 2u == 0u) {
                r = philox4x32_10(vec4<u32>(params.iteration, ids[robot], s, attempt / 2u), key);
                rc = r.x;
                rr = r.y;
            }
            let col = b.y + below(rc, w);
            let row = b.x + below(rr, h);
            let cell = row * params.width + col;
            if (labels[cell] == i32(robot)) {
                out = vec2<u32>(bitcast<u32>(pod[cell]) + 1u, cell);
                break;
            }
        }
    }
    samples[robot * params.samples + s] = out;
}

var<workgroup> red: array<vec2<u32>, ROBOT_GROUP>;

// One workgroup per robot (y): K rounds of "smallest order key above the last one", where the
// order key of a valid sample s is (~key, s) as a 64-bit number (best first, ties by index).
@compute @workgroup_size(ROBOT_GROUP)
fn top_k(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let robot = wg.y;
    let base = robot * params.samples;
    var prev = vec2<u32>(0u, 0u);
    var have_prev = false;
    for (var round = 0u; round < params.k; round++) {
        var best = vec2<u32>(0xffffffffu, 0xffffffffu);
        for (var s = lid; s < params.samples; s += ROBOT_GROUP) {
            let smp = samples[base + s];
            if (smp.x == 0u) {
                continue;
            }
            let o = vec2<u32>(~smp.x, s);
            if ((!have_prev || less64(prev, o)) && less64(o, best)) {
                best = o;
            }
        }
        red[lid] = best;
        workgroupBarrier();
        for (var stride = ROBOT_GROUP / 2u; stride > 0u; stride >>= 1u) {
            if (lid < stride && less64(red[lid + stride], red[lid])) {
                red[lid] = red[lid + stride];
            }
            workgroupBarrier();
        }
        let win = red[0];
        workgroupBarrier();
        if (lid == 0u) {
            if (win.x == 0xffffffffu && win.y == 0xffffffffu) {
                top[robot * params.k + round] = vec2<u32>(0xffffffffu, 0u);
            } else {
                let smp = samples[base + win.y];
                top[robot * params.k + round] = vec2<u32>(smp.y, smp.x);
            }
        }
        prev = win;
        have_prev = true;
    }
}
