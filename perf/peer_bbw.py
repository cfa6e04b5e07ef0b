"""libigl's bbw and biharmonic weights on the tube bench_weights writes
(perf/bench_weights.sh runs both). Needs python3-numpy / scipy from Debian
and libigl from PyPI in a virtual environment of the perf set-up.

    peer_bbw.py DIR    (DIR/tube.obj, DIR/handles.txt: vertex indices)

Prints one line per method: time, the energy sum_h w_h^T Q w_h / 2 with
libigl's own cotmatrix and Voronoi mass matrix (the operator libigl's bbw
minimises), the row sums before normalising, and the bounds."""
import sys
import time

import igl
import numpy as np


def read_obj(path):
    v, f = [], []
    with open(path) as fh:
        for line in fh:
            p = line.split()
            if not p:
                continue
            if p[0] == "v":
                v.append([float(x) for x in p[1:4]])
            elif p[0] == "f":
                f.append([int(x.split("/")[0]) - 1 for x in p[1:4]])
    return np.array(v, dtype=np.float64), np.array(f, dtype=np.int64)


def main():
    d = sys.argv[1]
    V, F = read_obj(d + "/tube.obj")
    b = np.loadtxt(d + "/handles.txt", dtype=np.int64).reshape(-1)
    H = len(b)
    bc = np.eye(H, dtype=np.float64)
    L = igl.cotmatrix(V, F)
    M = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_VORONOI)
    Mi = M.copy()
    Mi.data = 1.0 / Mi.data
    Q = (L.T @ (Mi @ L)).tocsr()

    def energy(W):
        return 0.5 * float(np.sum(W * (Q @ W)))

    t0 = time.perf_counter()
    Wh = igl.harmonic(V, F, b, bc, 2)
    th = time.perf_counter() - t0
    print("libigl biharmonic, %d vertices x %d handles: %.0f ms, weights in [%.3g, %.3g], energy %.9g"
          % (len(V), H, 1e3 * th, Wh.min(), Wh.max(), energy(Wh)))
    t0 = time.perf_counter()
    W = igl.bbw(V, F, b, bc)
    tb = time.perf_counter() - t0
    s = W.sum(axis=1)
    Wn = W / s[:, None]
    print("libigl bbw, %d vertices x %d handles: %.0f ms, rows sum to [%.3g, %.3g] before normalising, "
          "weights in [%.3g, %.3g], energy %.9g (normalised; %.9g as returned)"
          % (len(V), H, 1e3 * tb, s.min(), s.max(), Wn.min(), Wn.max(), energy(Wn), energy(W)))


if __name__ == "__main__":
    main()
