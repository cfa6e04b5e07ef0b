"""fit-skin against Dem Bones (py-dem-bones from PyPI, the benchmark's
virtual environment only): a 3000-vertex tube (60 rings x 50) with a
6-bone chain, 20 examples, (a) exact LBS data, (b) the same rig posed by
DQS, which LBS cannot reproduce. Both get bones=6, 4 influences, 30
iterations; RMS relative to the rest mesh's bounding-box diagonal, both
measured by posing each result with numpy LBS against the examples.
    build/perf-venv/bin/python perf/bench_fitskin.py  (perf/bench_fitskin.sh sets it up)"""
import os
import sys
import time

import numpy as np

TREE = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.join(TREE, "host", "python"))
os.environ.setdefault("DF_LIBRARY", os.path.join(TREE, "build", "release", "libdeform.so"))
import deform  # noqa: E402


def tube(rings=60, segments=50, length=3.0, radius=0.25):
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    y = np.linspace(0, length, rings)
    p = np.array([[np.cos(t) * radius, yy, np.sin(t) * radius] for yy in y for t in a], np.float32)
    tris = []
    for r in range(rings - 1):
        for s in range(segments):
            i, j = r * segments + s, r * segments + (s + 1) % segments
            tris += [(i, j, i + segments), (j, j + segments, i + segments)]
    return p, np.array(tris, np.uint32)


def rig(p, bones, length=3.0):
    """Smooth weights along y (a Gaussian per bone, the 4 largest kept)."""
    centers = (np.arange(bones) + 0.5) * length / bones
    w = np.exp(-((p[:, 1:2] - centers[None, :]) / (0.35 * length / bones)) ** 2)
    order = np.argsort(-w, 1)[:, :4]
    kw = np.take_along_axis(w, order, 1)
    kw /= kw.sum(1, keepdims=True)
    return order.astype(np.uint16), kw.astype(np.float32)


def chain_pose(rng, bones, length=3.0, max_angle=0.7):
    """Global 3x4 transforms of a chain: bone b turns about its root joint."""
    mats, g = [], np.eye(4)
    for b in range(bones):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        ang = rng.uniform(-max_angle, max_angle)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        r = np.eye(3) + np.sin(ang) * k + (1 - np.cos(ang)) * k @ k
        o = np.array([0, b * length / bones, 0])
        local = np.eye(4)
        local[:3, :3], local[:3, 3] = r, o - r @ o
        g = g @ local
        mats.append(g[:3].copy())
    return np.array(mats, np.float32)


def lbs(p, joints, weights, mats):
    out = np.zeros(p.shape)
    for k in range(joints.shape[1]):
        m = mats[joints[:, k]]
        out += weights[:, k:k + 1] * (np.einsum("vij,vj->vi", m[:, :, :3], p) + m[:, :, 3])
    return out


def rms(p, joints, weights, mats_per_example, examples):
    err = [np.sum((lbs(p, joints, weights, m) - x) ** 2) for m, x in zip(mats_per_example, examples)]
    return np.sqrt(np.sum(err) / (len(examples) * len(p)))


def main():
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("--csv", help="rows: data,ours_s,ours_rms,peer_s,peer_rms (RMS relative to the diagonal)")
    ap.add_argument("--repeats", type=int, default=1,
                    help="time each fit this many times, interleaved, and keep the best (a shared machine's wall "
                    "time only ever adds)")
    args = ap.parse_args()
    rows = []
    import py_dem_bones as pdb
    bones, n_examples = 6, 20
    p, tris = tube()
    diag = np.linalg.norm(p.max(0) - p.min(0))
    joints, weights = rig(p, bones)
    rng = np.random.default_rng(7)
    poses = [chain_pose(rng, bones) for _ in range(n_examples)]
    print("tube: %d vertices, %d examples, %d bones; diagonal %.3f" % (len(p), n_examples, bones, diag))
    with deform.Context() as ctx:
        for label, method in (("exact LBS", "lbs"), ("DQS bend", "dqs")):
            skin = deform.Skin(ctx, p, joints, weights, joint_count=bones, method=method)
            ex = np.stack([skin.run(m) for m in poses])
            ours_t, theirs_t = [], []
            for _ in range(max(1, args.repeats)):
                t0 = time.perf_counter()
                tr, jj, ww, rep = deform.fit_skin(ctx, p, ex, bones=bones, influences=4, iterations=30)
                ours_t.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                res = pdb.solve_skinning(p.astype(np.float64), ex.astype(np.float64), bones, faces=tris.tolist(),
                                         max_influences=4, iterations=30)
                theirs_t.append(time.perf_counter() - t0)
            ours_s, theirs_s = min(ours_t), min(theirs_t)
            if len(ours_t) > 1:
                print("%-10s %d runs each: ours %s s, Dem Bones %s s" % (
                    label, len(ours_t), " ".join("%.3f" % t for t in ours_t), " ".join("%.3f" % t for t in theirs_t)))
            ours = rms(p, jj, ww, tr.reshape(n_examples, bones, 3, 4), ex) / diag
            w_dense = np.asarray(res.weights).T  # (V, bones)
            nb = w_dense.shape[1]
            order = np.argsort(-w_dense, 1)[:, :min(4, nb)]
            tw = np.take_along_axis(w_dense, order, 1)
            tm = np.asarray(res.transforms)[:, :, :3, :]  # (F, bones, 3, 4), rest -> frame
            theirs = rms(p, order, tw, tm, ex) / diag
            print("%-10s ours:      %6.3f s, rms %.2e of the diagonal (%d iterations)" % (label, ours_s, ours,
                                                                                        rep["iterations"]))
            print("%-10s Dem Bones: %6.3f s, rms %.2e of the diagonal (%d bones)" % (label, theirs_s, theirs, nb))
            print("%-10s time ours / Dem Bones %.2f, rms ours / Dem Bones %.2f" % (label, ours_s / theirs_s,
                                                                                   ours / theirs))
            rows.append((method, ours_s, ours, theirs_s, theirs))
    if args.csv:
        with open(args.csv, "w") as f:
            f.write("data,ours_s,ours_rms,peer_s,peer_rms\n")
            for r in rows:
                f.write("%s,%.4f,%.3e,%.4f,%.3e\n" % r)


if __name__ == "__main__":
    main()
