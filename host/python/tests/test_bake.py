"""deform bake and its Dask driver: equal to a serial bake byte for byte,
surviving a killed worker, redoing corrupted outputs, and refusing bad
manifests before any work. Loopback only; each cluster is bounded in time."""
import filecmp
import json
import os
import shutil
import signal
import threading

import numpy as np
import pytest

import sys

import deform
import deform.bake
from conftest import DEFORM, deform_cli


def write_sequences(d):
    rows = []
    for k in range(12):
        v = np.zeros(72)
        v[3 * 18 + 2], v[3 * 1] = 0.1 * k, -0.05 * k
        rows.append(" ".join("%g" % x for x in list(v) + [0, 0.01 * k, 0]))
    (d / "poses.txt").write_text("# 24 axis-angles and a translation per frame\n" + "\n".join(rows) + "\n")
    rows = []
    for k in range(8):
        v = np.zeros(52)
        v[k] = 0.1 * k
        rows.append(" ".join("%g" % x for x in v))
    (d / "face_weights.txt").write_text("\n".join(rows) + "\n")


def make_bake(assets, d, jobs=None):
    """A folder with the assets, sequences and a manifest of 6 jobs (21 chunks; body2 shares body's model)."""
    d.mkdir(parents=True, exist_ok=True)
    for name in ("rig.glb", "face.glb", "body.dfbody"):
        shutil.copy(assets / name, d / name)
    write_sequences(d)
    jobs = jobs or [
        {"name": "bend", "kind": "gltf", "asset": "rig.glb", "animation": "bend", "fps": 10, "frames": [0, 20],
         "method": "dqs", "output": "out/bend/f_{frame:03}.obj"},
        {"name": "bend_dm", "kind": "gltf", "asset": "rig.glb", "animation": 0, "fps": 4, "frames": [2, 7],
         "method": "dm", "output": "out/bend_dm/{frame}.glb"},
        {"name": "body", "kind": "body", "asset": "body.dfbody", "betas": [1, -0.5], "poses": "poses.txt",
         "frames": [0, 11], "output": "out/body/b{frame:04}.ply"},
        {"name": "body2", "kind": "body", "asset": "body.dfbody", "betas": [-1, 0.3], "poses": "poses.txt",
         "frames": [0, 5], "output": "out/body2/{frame}.obj"},
        {"name": "body_dqs", "kind": "body", "asset": "synthetic", "poses": "poses.txt", "frames": [3, 9],
         "method": "dqs", "output": "out/body_dqs/{frame:02}.stl"},
        {"name": "face", "kind": "face", "asset": "face.glb", "identity": [0.5], "weights": "face_weights.txt",
         "frames": [0, 7], "output": "out/face/{frame:02}.off"},
    ]
    (d / "bake.json").write_text(json.dumps({"version": 1, "chunk_frames": 3, "jobs": jobs}, indent=1))
    return d / "bake.json"


def tree(d):
    """Every file under d (hidden ones included), relative."""
    return sorted(os.path.relpath(os.path.join(r, f), d) for r, _, fs in os.walk(d) for f in fs)


def same_tree(a, b):
    ta, tb = tree(a), tree(b)
    assert ta == tb
    for f in ta:
        assert filecmp.cmp(os.path.join(a, f), os.path.join(b, f), shallow=False), f
    return ta


@pytest.fixture(scope="module")
def serial(assets, tmp_path_factory):
    """The reference: one serial `deform bake`."""
    d = tmp_path_factory.mktemp("serial")
    manifest = make_bake(assets, d)
    r = deform_cli("bake", manifest)
    assert "0 skipped" in r.stdout
    return d / "out"


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client, LocalCluster
    c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(c)
    yield client
    client.close()
    c.close()


def test_plan_and_ledger(serial):
    files = tree(serial)
    assert sum(f.startswith("bend/f_") for f in files) == 21
    ledger = (serial / "body" / "body.done").read_text().splitlines()
    assert ledger[0].startswith("# libdeform bake ledger")
    assert [int(l.split()[0]) for l in ledger[1:]] == list(range(12))
    size = int(ledger[1].split()[1])
    assert size == os.path.getsize(serial / "body" / "b0000.ply")


def test_dask_equals_serial(assets, tmp_path, serial, cluster):
    manifest = make_bake(assets, tmp_path)
    seen = []
    total = deform.bake.run(manifest, client=cluster, progress=lambda *a: seen.append(a))
    assert total["chunks"] == 21 and total["written"] == 60 and total["skipped"] == 0
    assert seen[-1][:4] == (21, 21, 60, 60)
    same_tree(serial, tmp_path / "out")
    # A second run is a no-op: nothing written, no file touched.
    stamps = {f: os.stat(tmp_path / "out" / f).st_mtime_ns for f in tree(tmp_path / "out")}
    again = deform.bake.run(manifest, client=cluster)
    assert again["written"] == 0 and again["skipped"] == 60
    assert stamps == {f: os.stat(tmp_path / "out" / f).st_mtime_ns for f in tree(tmp_path / "out")}


def test_killed_worker(assets, tmp_path, serial, cluster):
    """SIGKILL one worker process after the first chunk: its chunks run again
    elsewhere (or on its restarted self), and the result is the serial one."""
    manifest = make_bake(assets, tmp_path)
    pids = cluster.run(os.getpid)
    victim = sorted(pids.values())[0]
    killed = threading.Event()

    def progress(done, *rest):
        if not killed.is_set():
            killed.set()
            os.kill(victim, signal.SIGKILL)

    total = deform.bake.run(manifest, client=cluster, progress=progress)
    assert killed.is_set() and total["chunks"] == 21
    cluster.wait_for_workers(2, timeout=60)
    assert victim not in cluster.run(os.getpid).values()
    same_tree(serial, tmp_path / "out")


def test_corrupted_and_missing_outputs_are_redone(assets, tmp_path, serial):
    manifest = make_bake(assets, tmp_path)
    r = deform_cli("bake", manifest, "--shard", "1/2")
    assert "0 skipped" in r.stdout
    out = tmp_path / "out"
    half = out / "body" / "b0001.ply"
    half.write_bytes(half.read_bytes()[: os.path.getsize(half) // 2])   # a truncated copy
    os.remove(out / "bend" / "f_010.obj")
    with deform.Context() as ctx:
        bake = deform.Bake(ctx, manifest)
        totals = {"written": 0, "redone": 0, "skipped": 0}
        for k in range(bake.chunk_count):
            r = bake.run_chunk(k)
            for key in totals:
                totals[key] += r[key]
    # Shard 1/2 left half the chunks; of those it wrote, two were damaged.
    assert totals["redone"] == 1 and totals["skipped"] > 0
    same_tree(serial, out)


BAD = {
    "missing asset": ({"asset": "nope.glb"}, "DF_ERR_IO", "asset"),
    "frames past the animation": ({"frames": [0, 40]}, "DF_ERR_INVALID_ARGUMENT", "past animation 'bend'"),
    "reversed frames": ({"frames": [5, 2]}, "DF_ERR_INVALID_ARGUMENT", "first frame is after the last"),
    "output under a file": ({"output": "rig.glb/f_{frame}.obj"}, "DF_ERR_IO", "is not a folder"),
    "output outside": ({"output": "../f_{frame}.obj"}, "DF_ERR_IO", "'..'"),
    "no {frame}": ({"output": "out/f.obj"}, "DF_ERR_INVALID_ARGUMENT", "no {frame}"),
    "unknown field": ({"fsp": 30}, "DF_ERR_INVALID_ARGUMENT", "fsp"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_manifest_fails_before_work(assets, tmp_path, case):
    change, status, text = BAD[case]
    good = {"name": "walk", "kind": "gltf", "asset": "rig.glb", "animation": "bend", "fps": 10,
            "frames": [0, 5], "output": "out/walk/{frame}.obj"}
    jobs = [dict(good), dict(good, name="bad_one", **change)]
    jobs[1]["output"] = change.get("output", "out/bad/{frame}.obj")
    manifest = make_bake(assets, tmp_path, jobs)
    with pytest.raises(deform.Error) as e:
        deform.bake.run(manifest, client=object())  # never reached: the checks come first
    assert e.value.name == status and text in e.value.message
    if case not in ("unknown field",):
        assert "bad_one" in e.value.message
    assert not (tmp_path / "out").exists()


def test_unwritable_output_folder(assets, tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes anywhere: the file-under-a-path case covers this as root")
    (tmp_path / "locked").mkdir()
    os.chmod(tmp_path / "locked", 0o500)
    manifest = make_bake(assets, tmp_path, [{"name": "x", "kind": "gltf", "asset": "rig.glb", "frames": [0, 0],
                                             "output": "locked/sub/{frame}.obj"}])
    with pytest.raises(deform.Error, match="not writable"):
        deform.bake.check(manifest)


def test_existing_scheduler(assets, tmp_path, serial, cluster):
    """python -m deform.bake --scheduler: the driver as a command, submitting
    to a running cluster (loopback), ends equal to the serial bake."""
    import subprocess
    manifest = make_bake(assets, tmp_path)
    r = subprocess.run([sys.executable, "-m", "deform.bake", str(manifest), "--scheduler",
                        cluster.scheduler.address], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "21 chunks: 60 frames written (0 redone), 0 skipped" in r.stdout
    assert "21/21 chunks, 60/60 frames" in r.stderr  # the progress line
    same_tree(serial, tmp_path / "out")


def test_killed_cli_bake_resumes(assets, tmp_path, serial):
    """deform bake SIGKILLed part-way (after its first ledger appears), then
    run again: the frames it finished are skipped and the result is the
    serial one, with no stray temporary file."""
    import subprocess
    import time
    manifest = make_bake(assets, tmp_path)
    p = subprocess.Popen([DEFORM, "bake", str(manifest), "-q"])
    ledger = tmp_path / "out" / "bend" / "bend.done"
    deadline = time.monotonic() + 120
    while not ledger.exists() and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    p.kill()
    p.wait()
    r = deform_cli("bake", manifest)
    import re
    skipped = int(re.search(r"(\d+) skipped", r.stdout).group(1))
    # killed: what its ledger recorded is skipped (at least the first
    # flush); finished before the kill: everything is
    assert skipped >= 1 if p.returncode != 0 else skipped == 60, (p.returncode, r.stdout)
    same_tree(serial, tmp_path / "out")
