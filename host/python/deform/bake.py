"""Bakes a manifest on Dask (docs/bake.md):

    python -m deform.bake MANIFEST [--scheduler tcp://HOST:PORT] [--workers N]

Without a scheduler it starts a LocalCluster of N single-threaded worker
processes; with one it submits to that cluster. One task per chunk; each
worker process keeps one libdeform context (pinned to a device by
--devices, round-robin over the workers, else by the worker's DF_DEVICE)
and the asset of its last chunk. Every job is checked with its asset
before any task is submitted. Chunks are idempotent (the ledger skips
what is done), so a task lost with its worker is simply run again."""
import argparse
import os
import sys
import time

from . import Bake, Context, Error

_worker_state = {}


def _worker_bake(manifest, backend, devices, allow_outside):
    """This process's context and open manifest (made once)."""
    key = (manifest, backend, tuple(devices or ()), allow_outside)
    state = _worker_state.get(key)
    if state is None:
        device = None
        if devices:
            try:
                from distributed import get_worker
                name = get_worker().name
            except (ImportError, ValueError):
                name = 0
            index = name if isinstance(name, int) else sum(map(ord, str(name)))
            device = devices[index % len(devices)]
        ctx = Context(backend=backend, device=device)
        state = (ctx, Bake(ctx, manifest, allow_outside_paths=allow_outside))
        _worker_state[key] = state
    return state[1]


def run_chunk(chunk, manifest, backend="auto", devices=None, allow_outside=False):
    """One task: bakes chunk `chunk`; returns its report and frame count."""
    bake = _worker_bake(manifest, backend, devices, allow_outside)
    report = bake.run_chunk(chunk)
    report["chunk"] = chunk
    report["frames"] = bake.chunk(chunk)[3]
    return report


def check(manifest, backend="auto", allow_outside=False):
    """Opens the manifest and checks every job with its asset (raises deform.Error naming the job)."""
    with Context(backend=backend) as ctx:
        bake = Bake(ctx, manifest, allow_outside_paths=allow_outside)
        for job in range(bake.job_count):
            bake.check_job(job)
        return bake.job_count, bake.chunk_count, bake.frame_count


def run(manifest, client=None, scheduler=None, workers=2, backend="auto", devices=None, allow_outside=False,
        retries=3, progress=None):
    """Checks, then bakes every chunk on Dask; returns the summed report.
    progress(done_chunks, chunk_count, done_frames, frame_count, seconds) is
    called after each chunk."""
    manifest = os.path.abspath(manifest)
    jobs, chunks, frames = check(manifest, backend, allow_outside)
    own = None
    if client is None:
        from distributed import Client, LocalCluster
        if scheduler:
            client = own = Client(scheduler)
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            client = own = Client(cluster)
    from distributed import as_completed
    t0 = time.monotonic()
    total = {"written": 0, "skipped": 0, "redone": 0, "chunks": 0, "frames": 0}
    try:
        futures = client.map(run_chunk, range(chunks), manifest=manifest, backend=backend, devices=devices,
                             allow_outside=allow_outside, pure=False, retries=retries)
        for future in as_completed(futures):
            r = future.result()
            for k in ("written", "skipped", "redone", "frames"):
                total[k] += r[k]
            total["chunks"] += 1
            if progress:
                progress(total["chunks"], chunks, total["frames"], frames, time.monotonic() - t0)
    finally:
        if own is not None:
            cluster = getattr(own, "cluster", None)
            own.close()
            if cluster is not None and not scheduler:
                cluster.close()
    total["seconds"] = time.monotonic() - t0
    return total


def _print_progress(done, chunks, frames_done, frames, seconds):
    rate = frames_done / seconds if seconds > 0 else 0.0
    sys.stderr.write("\rdeform.bake: %d/%d chunks, %d/%d frames, %.1f frames/s" % (done, chunks, frames_done, frames,
                                                                                   rate))
    if done == chunks:
        sys.stderr.write("\n")
    sys.stderr.flush()


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m deform.bake", description=__doc__.split("\n\n")[0])
    p.add_argument("manifest")
    p.add_argument("--scheduler", help="tcp://HOST:PORT of an existing Dask scheduler")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    p.add_argument("--backend", default="auto", choices=("auto", "opencl", "reference"))
    p.add_argument("--devices", help="comma-separated DF_DEVICE values, one per worker round-robin; "
                                     "'gpus': this machine's GPUs (a LocalCluster's workers)")
    p.add_argument("--retries", type=int, default=3, help="reruns of a chunk that raised (default 3)")
    p.add_argument("--allow-outside", action="store_true", help="the manifest may name paths outside its folder")
    p.add_argument("--quiet", "-q", action="store_true")
    a = p.parse_args(argv)
    if a.workers < 1:
        p.error("--workers must be at least 1")
    devices = a.devices.split(",") if a.devices else None
    if a.devices == "gpus":
        from . import devices as listed
        devices = [d["id"] for d in listed() if d["type"] == "gpu"] or None
    try:
        total = run(a.manifest, scheduler=a.scheduler, workers=a.workers, backend=a.backend, devices=devices,
                    allow_outside=a.allow_outside,
                    retries=a.retries, progress=None if a.quiet else _print_progress)
    except Error as e:
        sys.stderr.write("deform.bake: %s\n" % e)
        return 1
    if not a.quiet:
        print("%d chunks: %d frames written (%d redone), %d skipped, %.1f s (%.1f frames/s)" % (
            total["chunks"], total["written"], total["redone"], total["skipped"], total["seconds"],
            total["written"] / total["seconds"] if total["seconds"] > 0 else 0.0))
    return 0


if __name__ == "__main__":
    sys.exit(main())
