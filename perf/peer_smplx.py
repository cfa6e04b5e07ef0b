"""Bodies against smplx (PyPI; PyTorch from Debian's python3-torch, on the
CPU), on one model: the synthetic 24-joint body (`deform smpl --synthetic`,
7168 vertices, 10 shape and 207 pose directions) written as a .dfbody,
converted to SMPL's own model layout (the pickle smplx.SMPL loads:
v_template, shapedirs V x 3 x S, posedirs V x 3 x 207, J_regressor,
dense weights V x J, kintree_table, f) and loaded by smplx.SMPL from that
file. Both evaluate the same random batch (betas in [-2, 2], axis-angles
in [-0.6, 0.6]); the largest |ours - smplx| relative to the body's extent
checks that they are the same model before anything is timed.

Timed, median of --runs after a warm-up: smplx's forward (torch.no_grad,
torch threads = the machine's cores or PEER_THREADS) and ours through the
Python binding (deform.Body.run: the same call a smplx user would make,
Python overhead and the copy out included), ours first. bench_body times
ours from C (the sweep's body_b64). Debian's torch calls the system BLAS:
with the reference BLAS smplx's batch 64 took 282 ms here, with OpenBLAS
(libopenblas0-pthread, `.ci/deps perf`) 53 ms, and 24 ms with
OPENBLAS_NUM_THREADS=1 (OpenBLAS's threads and torch's OpenMP ones share
the cores), so the sweep runs it that way: the peer at its best.

    build/perf-venv/bin/python perf/peer_smplx.py [--batch 64] [--runs 9] [--csv FILE]
writes  batch,vertices,smplx_ms,ours_python_ms,max_diff_rel,torch_threads"""
import argparse
import os
import pickle
import sys
import tempfile
import time

import numpy as np

TREE = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.join(TREE, "host", "python"))
os.environ.setdefault("DF_LIBRARY", os.path.join(TREE, "build", "release", "libdeform.so"))
import deform  # noqa: E402


def read_dfbody(path):
    """The arrays of a .dfbody file (docs/cli.md, "The .dfbody format")."""
    raw = open(path, "rb").read()
    if raw[:8] != b"DFBODY\0\0":
        raise SystemExit("peer_smplx: %s is not a .dfbody file" % path)
    V, J, S, F, K = np.frombuffer(raw, np.uint32, 5, 16)
    V, J, S, F, K = int(V), int(J), int(S), int(F), int(K)
    off = 64

    def take(dtype, count):
        nonlocal off
        a = np.frombuffer(raw, dtype, count, off)
        off += a.nbytes
        return a

    m = {"parents": take(np.int32, J), "template": take(np.float32, 3 * V).reshape(V, 3),
         "faces": take(np.uint32, 3 * F).reshape(F, 3), "shape": take(np.float32, S * 3 * V).reshape(S, V, 3),
         "pose": take(np.float32, 9 * (J - 1) * 3 * V).reshape(9 * (J - 1), V, 3),
         "regressor": take(np.float32, J * V).reshape(J, V), "joints": take(np.uint16, V * K).reshape(V, K)}
    off += 2 * ((V * K) % 2)
    m["weights"] = take(np.float32, V * K).reshape(V, K)
    if off != len(raw):
        raise SystemExit("peer_smplx: %s: %d bytes read of %d" % (path, off, len(raw)))
    return m


def smpl_layout(m):
    """SMPL's model dictionary (the keys and shapes of SMPL_NEUTRAL.pkl)."""
    V, J = len(m["template"]), len(m["parents"])
    W = np.zeros((V, J))
    np.add.at(W, (np.repeat(np.arange(V), m["joints"].shape[1]), m["joints"].ravel()), m["weights"].ravel())
    return {"v_template": m["template"].astype(np.float64),
            "shapedirs": np.ascontiguousarray(m["shape"].transpose(1, 2, 0), dtype=np.float64),
            "posedirs": np.ascontiguousarray(m["pose"].transpose(1, 2, 0), dtype=np.float64),
            "J_regressor": m["regressor"].astype(np.float64), "weights": W,
            "kintree_table": np.stack([m["parents"].astype(np.int64), np.arange(J)]),
            "f": m["faces"].astype(np.int64)}


def median_ms(fn, runs):
    fn()  # warm-up
    t = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(t))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--runs", type=int, default=9)
    ap.add_argument("--csv")
    a = ap.parse_args()
    import torch
    import smplx
    threads = int(os.environ.get("PEER_THREADS", os.cpu_count() or 1))
    torch.set_num_threads(threads)
    B = a.batch
    with deform.Context() as ctx, tempfile.TemporaryDirectory() as tmp:
        body = deform.Body(ctx, synthetic=True)
        body.write(os.path.join(tmp, "synthetic.dfbody"))
        m = read_dfbody(os.path.join(tmp, "synthetic.dfbody"))
        S, J, V = m["shape"].shape[0], len(m["parents"]), len(m["template"])
        with open(os.path.join(tmp, "SMPL_NEUTRAL.pkl"), "wb") as f:
            pickle.dump(smpl_layout(m), f)
        model = smplx.SMPL(model_path=os.path.join(tmp, "SMPL_NEUTRAL.pkl"), batch_size=B, num_betas=S)
        rng = np.random.default_rng(7)
        betas = rng.uniform(-2, 2, (B, S)).astype(np.float32)
        poses = rng.uniform(-0.6, 0.6, (B, J, 3)).astype(np.float32)
        tb, tp = torch.from_numpy(betas), torch.from_numpy(poses)
        zero = torch.zeros(B, 3)

        def theirs():
            with torch.no_grad():
                return model(betas=tb, global_orient=tp[:, 0], body_pose=tp[:, 1:].reshape(B, -1), transl=zero).vertices

        # ours first: torch's OpenMP threads spin for a while after each of
        # its calls and would take the cores from ours
        ours = body.run(betas, poses)
        o_ms = median_ms(lambda: body.run(betas, poses), a.runs)
        extent = float(np.ptp(m["template"], axis=0).max())
        diff = float(np.abs(theirs().numpy() - ours).max()) / extent
        print("synthetic body in SMPL's layout: %d vertices, %d joints, %d shape + %d pose directions; "
              "largest |ours - smplx| %.2g of the extent" % (V, J, S, m["pose"].shape[0], diff))
        if not diff < 1e-4:
            raise SystemExit("peer_smplx: smplx and ours disagree (%.3g of the extent): not the same model" % diff)
        s_ms = median_ms(theirs, a.runs)
    print("batch %d: smplx %.2f ms (%.0f bodies/s, torch %s, %d threads); ours through Python %.2f ms (%.0f bodies/s), "
          "%.2fx smplx's speed" % (B, s_ms, 1e3 * B / s_ms, torch.__version__, threads, o_ms, 1e3 * B / o_ms, s_ms / o_ms))
    if a.csv:
        with open(a.csv, "w") as f:
            f.write("batch,vertices,smplx_ms,ours_python_ms,max_diff_rel,torch_threads\n")
            f.write("%d,%d,%.4f,%.4f,%.3g,%d\n" % (B, V, s_ms, o_ms, diff, threads))


if __name__ == "__main__":
    main()
