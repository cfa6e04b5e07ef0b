"""libigl's ARAP (PyPI, the benchmark's virtual environment only) on the
problem bench_solve --peer-dir wrote: the same tube, handles and targets,
the energy named on the handles file's first line (spokes or
spokes-and-rims: libigl's SPOKES / SPOKES_AND_RIMS), both starting from
the rest positions.
Timed: arap_precomputation for this handle set (libigl's set-up: the
cotangent matrices and the factorisation of the constrained system), and
single arap_solve iterations (max_iter 1, each continuing from the last;
the median after 10 warm-up iterations). Checked: libigl's positions after
10 iterations against ours after 10 (DIR/arap-N-ours10.f32), as the RMS
difference relative to the RMS displacement, so a peer solving another
problem shows up.

    build/perf-venv/bin/python perf/peer_arap.py DIR N [--runs K] [--csv FILE]
prints one line and, with --csv, writes
    vertices,igl_setup_ms,igl_iter_ms,igl_iter_min_ms,rel_diff_10"""
import argparse
import time

import igl
import numpy as np

from peer_bbw import read_obj  # the same OBJ reader (triangles, 0-based)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("n", type=int)
    ap.add_argument("--runs", type=int, default=20, help="single iterations timed after 10 warm-up ones")
    ap.add_argument("--csv")
    a = ap.parse_args()
    stem = "%s/arap-%d" % (a.dir, a.n)
    V, F = read_obj(stem + ".obj")
    with open(stem + "-handles.txt") as fh:
        first = fh.readline().split()
    energies = {"spokes": igl.ARAP_ENERGY_TYPE_SPOKES, "spokes-and-rims": igl.ARAP_ENERGY_TYPE_SPOKES_AND_RIMS}
    if first[:2] != ["#", "energy"] or len(first) < 3 or first[2] not in energies:
        raise SystemExit("peer_arap: %s-handles.txt does not name its energy" % stem)
    energy = first[2]
    h = np.loadtxt(stem + "-handles.txt").reshape(-1, 4)
    b = np.ascontiguousarray(h[:, 0].astype(np.int32))
    bc = np.ascontiguousarray(h[:, 1:4])
    ours10 = np.fromfile(stem + "-ours10.f32", dtype=np.float32).reshape(-1, 3).astype(np.float64)
    if len(V) != a.n or len(ours10) != a.n:
        raise SystemExit("peer_arap: %s holds %d vertices, expected %d" % (stem, len(V), a.n))

    def setup():
        d = igl.ARAPData()
        d.energy = energies[energy]
        d.max_iter = 1
        t0 = time.perf_counter()
        igl.arap_precomputation(V, F, 3, b, d)
        return time.perf_counter() - t0, d

    setup_s, d = setup()
    setup_s = min(setup_s, setup()[0])  # a second set-up: the first pays the imports' page faults
    U = V.copy()
    U[b] = bc
    times = []
    for k in range(10 + a.runs):
        t0 = time.perf_counter()
        U = igl.arap_solve(bc, d, U)
        times.append(time.perf_counter() - t0)
        if k == 9:
            disp = np.sqrt(np.mean(np.sum((U - V) ** 2, 1)))
            rel = np.sqrt(np.mean(np.sum((U - ours10) ** 2, 1))) / disp
    steady = np.array(times[10:])
    it_ms, it_min = 1e3 * float(np.median(steady)), 1e3 * float(steady.min())
    print("libigl ARAP (%s), %d vertices, %d handles: set-up %.1f ms, iteration median %.1f ms (min %.1f); "
          "after 10 iterations ours differs by %.3g of the displacement" % (energy, a.n, len(b), 1e3 * setup_s, it_ms, it_min, rel))
    if a.csv:
        with open(a.csv, "w") as f:
            f.write("vertices,igl_setup_ms,igl_iter_ms,igl_iter_min_ms,rel_diff_10\n")
            f.write("%d,%.3f,%.3f,%.3f,%.6g\n" % (a.n, 1e3 * setup_s, it_ms, it_min, rel))


if __name__ == "__main__":
    main()
