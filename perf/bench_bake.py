"""deform bake's throughput: a 64-job synthetic-body bake (each job its own
betas and a 16-frame pose sequence, PLY outputs) baked serially by
`deform bake` and on Dask with 1 and 2 worker processes (strong scaling),
and 32 jobs on 1 worker against 64 on 2 (weak scaling). Frames per
second, CSV to out/perf/bake.csv.
    PYTHONPATH=host/python /usr/bin/python3 perf/bench_bake.py [--jobs 64] [--frames 16] [--build DIR]"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

TREE = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.join(TREE, "host", "python"))


def manifest(d, jobs, frames, chunk):
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "poses.txt"), "w") as f:
        for k in range(frames):
            v = [0.0] * 72
            v[3 * 18 + 2], v[3 * 19 + 2], v[3 * 4] = 0.08 * k, -0.05 * k, 0.03 * k
            f.write(" ".join("%g" % x for x in v) + "\n")
    job_list = [{"name": "body%03d" % j, "kind": "body", "asset": "synthetic", "poses": "poses.txt",
                 "betas": [((j * 7) % 11 - 5) / 5.0, ((j * 3) % 7 - 3) / 3.0], "frames": [0, frames - 1],
                 "output": "out/body%03d/{frame:03}.ply" % j} for j in range(jobs)]
    path = os.path.join(d, "bake.json")
    with open(path, "w") as f:
        json.dump({"version": 1, "chunk_frames": chunk, "jobs": job_list}, f, indent=1)
    return path


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--jobs", type=int, default=64)
    p.add_argument("--frames", type=int, default=16)
    p.add_argument("--chunk", type=int, default=8)
    p.add_argument("--build", default=os.path.join(TREE, "build", "release"))
    p.add_argument("--csv", default=os.path.join("out", "perf", "bake.csv"))
    a = p.parse_args()
    os.environ.setdefault("DF_LIBRARY", os.path.join(a.build, "libdeform.so"))
    os.environ["PYTHONPATH"] = os.path.join(TREE, "host", "python") + os.pathsep + os.environ.get("PYTHONPATH", "")
    import deform.bake
    from distributed import Client, LocalCluster

    tmp = tempfile.mkdtemp(prefix="libdeform-bake-")
    rows = []

    def record(what, workers, jobs, seconds):
        frames = jobs * a.frames
        rows.append((what, workers, jobs, frames, seconds, frames / seconds))
        print("%-28s workers %d  jobs %3d  frames %5d  %7.2f s  %7.1f frames/s" % rows[-1], flush=True)

    try:
        m = manifest(os.path.join(tmp, "serial"), a.jobs, a.frames, a.chunk)
        t0 = time.monotonic()
        subprocess.run([os.path.join(a.build, "deform"), "bake", m, "-q"], check=True)
        record("serial deform bake", 1, a.jobs, time.monotonic() - t0)
        reference = os.path.join(tmp, "serial", "out")
        runs = ((1, a.jobs, "dask strong"), (2, a.jobs, "dask strong"), (1, a.jobs // 2, "dask weak"),
                (2, a.jobs, "dask weak"))
        for run, (workers, jobs, what) in enumerate(runs):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
            client.run(lambda: None)  # workers up before the clock starts
            d = os.path.join(tmp, "run%d" % run)
            m = manifest(d, jobs, a.frames, a.chunk)
            t0 = time.monotonic()
            total = deform.bake.run(m, client=client)
            record(what, workers, jobs, time.monotonic() - t0)
            assert total["written"] == jobs * a.frames, total
            client.close()
            cluster.close()
            if jobs == a.jobs:  # byte-identical to the serial bake
                r = subprocess.run(["diff", "-rq", reference, os.path.join(d, "out")], capture_output=True, text=True)
                assert r.returncode == 0, r.stdout[:2000]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    strong = [r for r in rows if r[0] == "dask strong"]
    weak = [r for r in rows if r[0] == "dask weak"]
    print("strong scaling 1 -> 2 workers: %.2fx (ideal 2); weak: efficiency %.2f (ideal 1)" % (
        strong[1][5] / strong[0][5], weak[1][5] / (2 * weak[0][5])))
    os.makedirs(os.path.dirname(a.csv), exist_ok=True)
    with open(a.csv, "w") as f:
        f.write("what,workers,jobs,frames,seconds,frames_per_second\n")
        for r in rows:
            f.write("%s,%d,%d,%d,%.3f,%.2f\n" % r)


if __name__ == "__main__":
    main()
