"""Fixtures for the binding's tests: the library from the tree's build
(DF_LIBRARY overrides), the deform command beside it, and small assets
made with it."""
import os
import subprocess
import sys

import pytest

TREE = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
sys.path.insert(0, os.path.join(TREE, "host", "python"))
BUILD = os.environ.get("DF_BUILD", os.path.join(TREE, "build", "release"))
os.environ.setdefault("DF_LIBRARY", os.path.join(BUILD, "libdeform.so"))
# Worker processes Dask spawns import the package from here too.
os.environ["PYTHONPATH"] = os.path.join(TREE, "host", "python") + os.pathsep + os.environ.get("PYTHONPATH", "")
DEFORM = os.path.join(BUILD, "deform")


def deform_cli(*args, check=True):
    return subprocess.run([DEFORM, *map(str, args)], check=check, capture_output=True, text=True)


@pytest.fixture(scope="session")
def assets(tmp_path_factory):
    """rig.glb (the demo's bending cylinder), face.glb, body.dfbody."""
    d = tmp_path_factory.mktemp("assets")
    deform_cli("demo", "--out", d / "demo", "-q")
    os.replace(d / "demo" / "demo_rig.glb", d / "rig.glb")
    deform_cli("face-fit", "--write-synthetic", d / "face.glb", "--resolution", 12, "--identities", 3, "-q")
    deform_cli("smpl", "--synthetic", "--write-model", d / "body.dfbody", "-q")
    return d


@pytest.fixture
def ctx():
    import deform
    with deform.Context() as c:
        yield c
