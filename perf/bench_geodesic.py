"""Heat-method geodesics against potpourri3d (geometry-central's heat
method, PyPI, the benchmark's virtual environment only) on the same
mesh: a wobbly tube of about 10^5 vertices (316 rings x 316). Both use
t = h^2 (potpourri3d: t_coef 1, use_robust False, so both run on the
input triangulation). Reported: the set-up (factorisations), the time per
source of one-source runs, ours also per source when 16 fields go in one
run (they share the worker threads), and the mean |ours - theirs|
relative to the largest distance.
    build/perf-venv/bin/python perf/bench_geodesic.py  (perf/bench_geodesic.sh sets it up)"""
import os
import sys
import time

import numpy as np

TREE = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.join(TREE, "host", "python"))
os.environ.setdefault("DF_LIBRARY", os.path.join(TREE, "build", "release", "libdeform.so"))
import deform  # noqa: E402


def wobbly_tube(rings, segments, length=6.0, radius=0.5):
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    y = np.linspace(0, length, rings)
    r = radius * (1 + 0.25 * np.sin(3 * y)[:, None] + 0.05 * np.cos(5 * a)[None, :])
    p = np.stack([np.cos(a)[None, :] * r, np.repeat(y[:, None], segments, 1), np.sin(a)[None, :] * r], 2)
    p = p.reshape(-1, 3).astype(np.float32)
    i = (np.arange(rings - 1)[:, None] * segments + np.arange(segments)[None, :]).ravel()
    j = (np.arange(rings - 1)[:, None] * segments + (np.arange(segments)[None, :] + 1) % segments).ravel()
    t = np.concatenate([np.stack([i, j, i + segments], 1), np.stack([j, j + segments, i + segments], 1)])
    return p, t.astype(np.uint32)


def best(fn, runs):
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("--rings", type=int, default=316)
    ap.add_argument("--sources", type=int, default=8, help="one-source runs timed (the best is kept)")
    ap.add_argument("--csv", help="rows: what,vertices,ours_ms,peer_ms")
    args = ap.parse_args()
    p, t = wobbly_tube(args.rings, args.rings)
    n = len(p)
    rng = np.random.default_rng(3)
    srcs = rng.choice(n, args.sources, replace=False)
    print("wobbly tube: %d vertices, %d triangles" % (n, len(t)))
    rows = []
    with deform.Context() as ctx:
        setup_s, g = best(lambda: deform.Geodesic(ctx, p, t), 3)
        print("ours:  set-up %.3f s (%d factor nonzeros)" % (setup_s, g.report["factor_nonzeros"]))
        one_s, ours = best(lambda: g(int(srcs[0])), args.sources)
        batch_s, _ = best(lambda: g.fields([[int(s)] for s in rng.choice(n, 16, replace=False)]), 3)
        print("ours:  %.1f ms per source alone, %.1f ms per source in 16-field runs" % (1e3 * one_s, 1e3 * batch_s / 16))
        rows += [("setup", n, 1e3 * setup_s), ("source", n, 1e3 * one_s), ("source_in_16", n, 1e3 * batch_s / 16)]
    peer = {}
    try:
        import potpourri3d as pp3d
    except ImportError:
        print("potpourri3d not installed: sh perf/bench_geodesic.sh installs it into build/perf-venv")
        pp3d = None
    if pp3d:
        v64, f64 = p.astype(np.float64), t.astype(np.int64)
        setup_p, solver = best(lambda: pp3d.MeshHeatMethodDistanceSolver(v64, f64, t_coef=1.0, use_robust=False), 3)
        one_p, theirs = best(lambda: solver.compute_distance(int(srcs[0])), args.sources)
        peer = {"setup": 1e3 * setup_p, "source": 1e3 * one_p, "source_in_16": 1e3 * one_p}
        diff = np.abs(ours - theirs).mean() / theirs.max()
        print("potpourri3d: set-up %.3f s, %.1f ms per source" % (setup_p, 1e3 * one_p))
        print("ours / potpourri3d: set-up %.2f, per source %.2f (alone), %.2f (in 16-field runs); mean |difference| "
              "%.2e of the largest distance" % (setup_s / setup_p, one_s / one_p, batch_s / 16 / one_p, diff))
    if args.csv:
        with open(args.csv, "w") as f:
            f.write("what,vertices,ours_ms,peer_ms\n")
            for what, nv, ms in rows:
                f.write("%s,%d,%.3f,%s\n" % (what, nv, ms, "%.3f" % peer[what] if what in peer else ""))


if __name__ == "__main__":
    main()
