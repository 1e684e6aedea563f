#!/usr/bin/env python3
"""The same iteration in the SciPy stack, for the ratio in BENCHMARKS.md.

What a researcher would write: cKDTree for the Voronoi labels, numpy for the Monte Carlo
samples and the swept sensing decay (distance of the cells to each path segment), scikit-image's MCP (Dijkstra) for the navigation function on
each robot's cells, np.gradient for the control. It is a benchmark, not a dependency.

    python3 benches/scipy_iteration.py large-scenarios/synthetic-1000-64.toml [--iterations 5]

Prints the median seconds per stage and per iteration, then runs `podsearch run` on the same
scenario (release build, CPU backend) and prints the ratio of the two medians.
"""
import argparse, json, math, os, subprocess, sys, tempfile, time, tomllib
import numpy as np
from scipy.spatial import cKDTree
from skimage.draw import polygon as draw_polygon
from skimage.graph import MCP


def load(path):
    with open(path, "rb") as f:
        s = tomllib.load(f)
    w, h = s["grid"]["width"], s["grid"]["height"]
    blocked = np.zeros((h, w), bool)
    for ob in s.get("obstacles", []):
        pts = np.array(ob["points"])
        rr, cc = draw_polygon(pts[:, 1] - 0.5, pts[:, 0] - 0.5, shape=(h, w))
        blocked[rr, cc] = True
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    pod = np.full((h, w), s["pod"].get("floor", 0.0))
    for g in s["pod"]["gaussians"]:
        pod += g.get("weight", 1.0) * np.exp(-((xx - g["x"]) ** 2 + (yy - g["y"]) ** 2) / (2 * g["sigma"] ** 2))
    pod[blocked] = 0
    rng = np.random.default_rng(s["search"].get("seed", 1))
    free = np.flatnonzero(~blocked.ravel())
    cells = rng.choice(free, s["robots"]["random"], replace=False)
    robots = np.stack([cells % w + 0.5, cells // w + 0.5], 1)
    sr = s["search"]
    n_samples = sr.get("samples") or math.ceil(math.log(1 - sr["confidence"]) / math.log(1 - sr["alpha"]))
    return blocked, pod.astype(np.float32), robots, sr, n_samples


def iteration(blocked, pod, robots, sr, n_samples, rng, t):
    h, w = blocked.shape
    beta, R, umax = sr["beta"], sr["sensing_radius"], sr["u_max"]
    dt, steps = 0.5, 40
    # 1. labels
    t0 = time.perf_counter()
    free = np.flatnonzero(~blocked.ravel())
    centres = np.stack([free % w + 0.5, free // w + 0.5], 1)
    _, nearest = cKDTree(robots).query(centres)
    labels = np.full(h * w, -1, np.int32)
    labels[free] = nearest
    t1 = time.perf_counter()
    # 2. Monte Carlo samples: N uniform cells of each D_i, best value
    order = np.argsort(labels, kind="stable")
    sorted_labels = labels[order]
    starts = np.searchsorted(sorted_labels, np.arange(len(robots)))
    ends = np.searchsorted(sorted_labels, np.arange(len(robots)), side="right")
    goals = []
    flat = pod.ravel()
    for i in range(len(robots)):
        own = order[starts[i]:ends[i]]
        if len(own) == 0:  # the loose control below can stack robots; such a robot stays
            goals.append(int(np.ravel_multi_index((int(robots[i][1]) % h, int(robots[i][0]) % w), (h, w))))
            continue
        pick = own[rng.integers(0, len(own), n_samples)]
        goals.append(pick[np.argmax(flat[pick])])
    t2 = time.perf_counter()
    # 3-4. navigation function per robot (Dijkstra on its cells, cropped to its box)
    lab2 = labels.reshape(h, w)
    fields = []
    for i in range(len(robots)):
        own = order[starts[i]:ends[i]]
        if len(own) == 0:
            fields.append(None)
            continue
        rows, cols = np.unravel_index(own, (h, w))
        r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
        cost = np.where(lab2[r0:r1, c0:c1] == i, 1.0, np.inf)
        g = (min(max(goals[i] // w - r0, 0), r1 - r0 - 1), min(max(goals[i] % w - c0, 0), c1 - c0 - 1))
        m = MCP(cost, fully_connected=False)
        f, _ = m.find_costs([g])
        fields.append((r0, c0, f))
    t3 = time.perf_counter()
    # 5. control: gradient descent on the field with the saturated law
    paths = []
    for i, fld in enumerate(fields):
        if fld is None:
            continue
        r0, c0, f = fld
        fz = np.where(np.isfinite(f), f, np.nanmax(np.where(np.isfinite(f), f, np.nan)) + 1)
        if min(fz.shape) < 2:
            fz = np.pad(fz, ((0, 1), (0, 1)), mode="edge")
        gy, gx = np.gradient(fz)
        p = robots[i].copy()
        path = [p.copy()]
        goal = np.array([goals[i] % w + 0.5, goals[i] // w + 0.5])
        for _ in range(steps):
            r, c = int(p[1]) - r0, int(p[0]) - c0
            r, c = min(max(r, 0), f.shape[0] - 1), min(max(c, 0), f.shape[1] - 1)
            k = np.linalg.norm(p - goal)
            u = -k * np.array([gx[r, c], gy[r, c]])
            n = np.linalg.norm(u)
            if n > umax:
                u = u / n * umax
            p = p + u * dt
            path.append(p.copy())
            if np.linalg.norm(p - goal) < 0.05:
                break
        robots[i] = p
        paths.append(np.array(path))
    t4 = time.perf_counter()
    # 6. swept sensing: each robot decays, once, every cell whose centre is within R of its
    #    polyline (distance from every cell centre of the path's box to every segment)
    counts = np.zeros(h * w, np.int32)
    for pts in paths:
        lo = np.clip(np.floor(pts.min(0) - R).astype(int), 0, [w, h])
        hi = np.clip(np.ceil(pts.max(0) + R).astype(int), 0, [w, h])
        if (hi <= lo).any():  # the loose control can leave the grid
            continue
        yy, xx = np.mgrid[lo[1]:hi[1], lo[0]:hi[0]]
        q = np.stack([xx.ravel() + 0.5, yy.ravel() + 0.5], 1)
        a, b = pts[:-1], pts[1:]
        d = b - a
        l2 = np.maximum((d * d).sum(1), 1e-18)
        t = np.clip(((q[:, None, :] - a[None]) * d[None]).sum(2) / l2, 0, 1)
        near = a[None] + t[..., None] * d[None]
        hit = (((q[:, None, :] - near) ** 2).sum(2) <= R * R).any(1)
        counts[(yy.ravel() * w + xx.ravel())[hit]] += 1
    flat *= np.power(np.float32(beta), counts)
    t5 = time.perf_counter()
    return dict(labels=t1 - t0, sampling=t2 - t1, navfn=t3 - t2, control=t4 - t3, sensing=t5 - t4, total=t5 - t0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario")
    ap.add_argument("--iterations", type=int, default=5)
    ap.add_argument("--podsearch", default="target/release/podsearch")
    a = ap.parse_args()
    blocked, pod, robots, sr, n_samples = load(a.scenario)
    rng = np.random.default_rng(1)
    times = [iteration(blocked, pod, robots, sr, n_samples, rng, t) for t in range(a.iterations)]
    med = {k: float(np.median([t[k] for t in times])) for k in times[0]}
    print("scipy  median ms:", "  ".join(f"{k} {v * 1e3:.1f}" for k, v in med.items()))
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([a.podsearch, "run", a.scenario, "--out", d, "--backend", "cpu", "--no-figures",
                        "--iterations", str(max(a.iterations, 30))], check=True, stdout=subprocess.DEVNULL)
        m = json.load(open(os.path.join(d, "metrics.json")))["stage_median_seconds"]
    print("podsearch median ms:", "  ".join(f"{k} {v * 1e3:.2f}" for k, v in m.items()))
    print(f"ratio (scipy / podsearch, whole iteration): {med['total'] / m['total']:.0f}x")


if __name__ == "__main__":
    main()
