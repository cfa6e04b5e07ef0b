"""The binding against numpy formulas and the C library's own results."""
import os

import numpy as np
import pytest

import deform


def tube(rings=12, segments=10, length=2.0):
    """A closed-side tube along y, two joints (weights ramp along y)."""
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    y = np.linspace(0, length, rings)
    p = np.array([[np.cos(t) * 0.3, yy, np.sin(t) * 0.3] for yy in y for t in a], np.float32)
    tris = []
    for r in range(rings - 1):
        for s in range(segments):
            i, j = r * segments + s, r * segments + (s + 1) % segments
            tris += [(i, j, i + segments), (j, j + segments, i + segments)]
    w1 = np.clip(p[:, 1] / length, 0, 1)
    joints = np.tile(np.array([0, 1], np.uint16), (len(p), 1))
    weights = np.stack([1 - w1, w1], 1).astype(np.float32)
    return p, np.array(tris, np.uint32), joints, weights


def rot_z(angle, origin=(0, 0, 0)):
    c, s = np.cos(angle), np.sin(angle)
    r = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], np.float32)
    o = np.array(origin, np.float32)
    return np.hstack([r, (o - r @ o)[:, None]]).astype(np.float32)


def lbs(p, joints, weights, mats):
    out = np.zeros_like(p, dtype=np.float64)
    for k in range(joints.shape[1]):
        m = mats[joints[:, k]]
        out += weights[:, k:k + 1] * (np.einsum("vij,vj->vi", m[:, :, :3], p) + m[:, :, 3])
    return out


def test_context(ctx):
    assert ctx.backend in ("opencl", "reference")
    assert ctx.device_name
    with deform.Context(backend="reference") as ref:
        assert ref.backend == "reference"


def test_devices(ctx):
    listed = deform.devices()
    if ctx.backend == "opencl":
        chosen = [d for d in listed if d["chosen"]]
        assert len(chosen) == 1 and chosen[0]["name"] in ctx.device_name
        with deform.Context(device=chosen[0]["id"]) as c:
            assert c.device_name == ctx.device_name
    with pytest.raises(deform.Error, match="no device 9 on platform 9"):
        deform.devices("9:9")


def test_errors_carry_status_and_message(ctx):
    p, t, j, w = tube()
    w = w.copy()
    w[6, 0] = -0.25
    with pytest.raises(deform.Error) as e:
        deform.Skin(ctx, p, j, w)
    assert e.value.name == "DF_ERR_NEGATIVE_WEIGHT"
    assert e.value.status == deform._ffi.lib.DF_ERR_NEGATIVE_WEIGHT
    assert "vertex 6" in e.value.message and "negative" in e.value.message


def test_wrong_shapes_are_named(ctx):
    p, t, j, w = tube()
    with pytest.raises(ValueError, match="positions"):
        deform.Skin(ctx, p[:, :2], j, w)
    skin = deform.Skin(ctx, p, j, w)
    with pytest.raises(ValueError, match="2 joint matrices"):
        skin.run(np.zeros((3, 12)))


def test_lbs_matches_numpy_and_converts_dtypes(ctx):
    p, t, j, w = tube()
    mats = np.stack([rot_z(0.0), rot_z(0.7, (0, 1, 0))])
    want = lbs(p, j, w, mats)
    # float64, Fortran-ordered inputs are converted once
    skin = deform.Skin(ctx, np.asfortranarray(p.astype(np.float64)), j.astype(np.int64), w)
    got = skin.run(mats.astype(np.float64))
    assert got.dtype == np.float32 and got.shape == p.shape
    assert np.abs(got - want).max() < 1e-5
    np.testing.assert_allclose(skin.run(np.concatenate([mats, np.tile([[[0, 0, 0, 1]]], (2, 1, 1))], 1)), got)


@pytest.mark.parametrize("method", ["dqs", "cor", "dm", "ddm"])
def test_methods_match_reference_backend(ctx, method):
    p, t, j, w = tube()
    mats = np.stack([rot_z(0.0), rot_z(0.9, (0, 1, 0))])
    results = []
    for c in (ctx, deform.Context(backend="reference")):
        skin = deform.Skin(c, p, j, w)
        if method == "cor":
            centers = skin.cor_centers(t)
            assert centers.shape == p.shape and np.all(np.isfinite(centers))
        elif method == "dm":
            assert skin.delta_mush(t, iterations=5)["max_delta"] > 0
        elif method == "ddm":
            skin.direct_delta_mush(t, iterations=5)
        skin.set_method(method)
        rest = skin.run(np.stack([rot_z(0), rot_z(0)]))
        assert np.abs(rest - p).max() < 1e-4, method + " at the rest pose is not the rest mesh"
        results.append(skin.run(mats))
    assert np.abs(results[0] - results[1]).max() < 1e-3
    assert np.abs(results[0] - lbs(p, j, w, mats)).max() > 1e-3, method + " equals LBS on a bend"


def test_blendshapes_and_rig(ctx):
    p, t, j, w = tube()
    rng = np.random.default_rng(1)
    deltas = rng.normal(size=(3, len(p), 3)).astype(np.float32) * 0.01
    weights = np.array([0.5, -0.25, 1.0], np.float32)
    got = deform.Blendshapes(ctx, p, deltas).run(weights)
    assert np.abs(got - (p + np.tensordot(weights, deltas, 1))).max() < 1e-5
    rig = deform.Rig(ctx, p, j, w, targets=deltas)
    mats = np.stack([np.stack([rot_z(0), rot_z(a, (0, 1, 0))]) for a in (0.3, -0.5)])
    tw = np.stack([weights, weights[::-1]])
    batch = rig.run(mats, tw)
    assert batch.shape == (2, len(p), 3)
    for b in range(2):
        morphed = p + np.tensordot(tw[b], deltas, 1)
        assert np.abs(batch[b] - lbs(morphed, j, w, mats[b])).max() < 1e-5


def test_mesh_round_trip(tmp_path):
    p, t, _, _ = tube()
    for ext in ("obj", "ply", "off"):
        path = tmp_path / ("m." + ext)
        deform.write_mesh(path, p, t)
        m = deform.read_mesh(path)
        np.testing.assert_array_equal(m.triangles, t)
        assert np.abs(m.positions - p).max() < (1e-6 if ext != "off" else 1e-5)
    with pytest.raises(deform.Error) as e:
        deform.read_mesh(tmp_path / "missing.obj")
    assert e.value.name == "DF_ERR_IO"


def test_arap_and_laplacian_follow_a_rigid_motion(ctx):
    p, t, _, _ = tube()
    handles = np.array([0, 1, 2, len(p) - 1, len(p) - 2, len(p) - 5], np.uint32)
    m = rot_z(0.4, (0.2, 0.5, 0))
    moved = p @ m[:, :3].T + m[:, 3]
    # A fixed count: the relative energy test is ill-posed where the optimum has E = 0.
    arap = deform.Arap(ctx, p, t, handles, iterations=300)  # ARAP from rest converges linearly
    got = arap.run(moved[handles])
    assert arap.report["iterations"] >= 1
    assert np.abs(got - moved).max() < 2e-3
    # Linearised rotations do not reproduce a 23 degree turn exactly, but
    # they must beat the naive editor, which keeps the rest deltas unrotated.
    err = {mode: np.abs(deform.LaplacianEdit(ctx, p, t, handles, mode=mode).run(moved[handles]) - moved).max()
           for mode in ("naive", "rotation_invariant")}
    assert err["rotation_invariant"] < 0.5 * err["naive"], err
    shifted = p + np.float32([0.1, 0.2, -0.1])
    lap = deform.LaplacianEdit(ctx, p, t, handles)
    assert np.abs(lap.run(shifted[handles]) - shifted).max() < 1e-3


def test_rbf_interpolates_its_centers(ctx):
    rng = np.random.default_rng(2)
    c = rng.uniform(-1, 1, (40, 2)).astype(np.float32)
    v = np.stack([np.sin(c[:, 0]) + c[:, 1], c[:, 0] * c[:, 1]], 1).astype(np.float32)
    rbf = deform.Rbf(ctx, c, v, kernel="polyharmonic", power=3, tail="linear")
    assert np.abs(rbf(c) - v).max() < 1e-3
    assert rbf(rng.uniform(-1, 1, (5, 2))).shape == (5, 2)


def test_pca_round_trip(ctx):
    rng = np.random.default_rng(3)
    x = (rng.normal(size=(6, 1)) * rng.normal(size=(1, 30)) + rng.normal(size=(6, 30)) * 0.1).astype(np.float32)
    pca = deform.Pca(ctx, x)
    assert np.all(np.diff(pca.variances) <= 0)
    np.testing.assert_allclose(pca.basis @ pca.basis.T, np.eye(pca.components), atol=1e-4)
    c = pca.project(x[2])
    assert np.abs(pca.run(c) - x[2]).max() < 1e-4


def test_body(ctx, assets):
    body = deform.Body(ctx, assets / "body.dfbody")
    synth = deform.Body(ctx, synthetic=True)
    assert body.vertex_count == synth.vertex_count and body.faces.shape[1] == 3
    poses = np.zeros((2, body.joint_count, 3), np.float32)
    poses[1, 18] = [0, 0, 0.8]
    out, joints = body.run(betas=np.zeros((2, body.shape_count)), poses=poses,
                           translations=[[0, 0, 0], [1, 2, 3]], joints=True)
    assert out.shape == (2, body.vertex_count, 3) and joints.shape == (2, body.joint_count, 3)
    with deform.Context(backend="reference") as ref:
        want = deform.Body(ref, assets / "body.dfbody").run(poses=poses[1], translations=[1, 2, 3])
    assert np.abs(out[1] - want).max() < 1e-4
    assert np.abs(out[0] - out[1]).max() > 0.1


def test_face_fit_recovers_weights(ctx, assets):
    g = deform.Gltf(ctx, assets / "face.glb")
    face = deform.Face(ctx, g)
    assert face.identity_count == 3 and face.expression_count == 52 and "jawOpen" in face.expression_names
    expr = np.zeros(52, np.float32)
    expr[[3, 17, 25]] = [0.6, 0.3, 0.9]
    ident = np.float32([0.5, -0.2, 0.1])
    target = face.run(ident, expr)
    fi, fe, rep = face.fit(target)
    assert rep["rms"] < 1e-4
    assert np.abs(fe - expr).max() < 1e-2 and np.abs(fi - ident).max() < 1e-2


def test_psd_reproduces_its_example(ctx):
    p, t, j, w = tube()
    corr = np.zeros((2, len(p), 3), np.float32)
    corr[1, :, 0] = 0.05 * p[:, 1]
    q0, q1 = [0, 0, 0, 1], [0, 0, np.sin(0.4), np.cos(0.4)]
    psd = deform.Psd(ctx, p, j, w, drivers=[1], example_rotations=[[q0], [q1]], correctives=corr, joint_count=2)
    ident = np.stack([rot_z(0), rot_z(0)])
    assert np.abs(psd.run([q1], ident) - (p + corr[1])).max() < 1e-4
    assert np.abs(psd.run([q0], ident) - p).max() < 1e-4


def test_weights_partition_of_unity_and_prune(ctx):
    p, t, _, _ = tube()
    w, rep = deform.weights(ctx, p, t, points=[[0.3, 0, 0], [0.3, 1, 0], [0.3, 2, 0]], method="idw")
    assert w.shape == (len(p), 3)
    assert np.abs(w.sum(1) - 1).max() < 1e-5 and rep["partition_error"] < 1e-5
    joints, pruned = deform.prune_weights(ctx, w, influences=2)
    assert joints.shape == (len(p), 2) and np.abs(pruned.sum(1) - 1).max() < 1e-5


def test_biharmonic_weights_by_both_solvers(ctx):
    p, t, _, _ = tube()
    handles = [[0.3, 0, 0], [0.3, 1, 0], [0.3, 2, 0]]
    wd, rd = deform.weights(ctx, p, t, points=handles, method="biharmonic", solver="direct")
    wc, rc = deform.weights(ctx, p, t, points=handles, method="biharmonic", solver="cg", tolerance=1e-9)
    assert rd["solver_iterations"] == 0 and rd["solver_residual"] < 1e-12
    assert rc["solver_iterations"] > 0
    assert np.abs(wd - wc).max() < 1e-5 and abs(rd["energy"] - rc["energy"]) < 1e-6 * rd["energy"]
    with pytest.raises(ValueError, match="solver"):
        deform.weights(ctx, p, t, points=handles, method="biharmonic", solver="lu")


def test_geodesic_on_a_plane(ctx):
    n = 33
    ys, xs = np.mgrid[0:n, 0:n]
    p = np.stack([xs.ravel() * 2.0 / (n - 1) - 1, ys.ravel() * 2.0 / (n - 1) - 1, 0 * xs.ravel()], 1)
    a = (ys[:-1, :-1] * n + xs[:-1, :-1]).ravel()
    t = np.concatenate([np.stack([a, a + 1, a + n + 1], 1), np.stack([a, a + n + 1, a + n], 1)])
    g = deform.Geodesic(ctx, p, t)
    assert g.report["components"] == 1
    centre = (n // 2) * n + n // 2
    d = g(centre)
    assert d.shape == (n * n,) and d[centre] == 0
    assert np.abs(d - np.hypot(p[:, 0], p[:, 1])).mean() < 0.03
    two = g.fields([[0], [centre, 0]])
    assert two.shape == (2, n * n) and np.all(two[1] <= two[0] + 0.05)  # about the nearer of the two
    with pytest.raises(deform.Error, match="source 0 is vertex"):
        g(n * n)
    w, rep = deform.weights(ctx, p, t, points=[[-1, -1, 0], [1, 1, 0]], method="geodesic")
    assert np.abs(w.sum(1) - 1).max() < 1e-5 and w[0, 0] == 1


def test_gltf_pose_and_write(ctx, assets, tmp_path):
    g = deform.Gltf(ctx, assets / "rig.glb")
    assert g.animations and g.animations[0][0] == "bend"
    g.animate("bend", 1.0)
    g.pose("dqs")
    m = g.posed_mesh()
    d = g.draw(0)
    np.testing.assert_array_equal(d["positions"], m.positions)
    g.write(tmp_path / "frame.glb")
    again = deform.Gltf(ctx, tmp_path / "frame.glb")
    again.pose()
    assert np.abs(again.posed_mesh().positions - m.positions).max() < 1e-6
    with pytest.raises(deform.Error, match="bend"):
        g.animate("walk", 0.0)
    # the asset itself with new geometry: it still animates, and its rest is the new shape
    rest = deform.Gltf(ctx, assets / "rig.glb")
    rest.pose()
    p = rest.posed_mesh().positions
    moved = p + np.array([0.0, 0.0, 0.5], np.float32) * p[:, 1:2]
    rest.write_deformed(tmp_path / "sheared.glb", moved)
    again = deform.Gltf(ctx, tmp_path / "sheared.glb")
    assert again.animations == rest.animations
    again.pose()
    assert np.abs(again.posed_mesh().positions - moved).max() < 1e-5


def test_readme_example(assets, tmp_path):
    """The README's five lines, as written there."""
    import re
    readme = open(os.path.join(os.path.dirname(__file__), "..", "..", "..", "README.md")).read()
    code = re.search(r"```python\n(.*?)```", readme, re.S).group(1)
    code = code.replace("Fox.glb", str(assets / "rig.glb")).replace('"Run"', '"bend"')
    code = code.replace("fox_run.glb", str(tmp_path / "fox_run.glb"))
    exec(compile(code, "README.md", "exec"), {})
    assert os.path.getsize(tmp_path / "fox_run.glb") > 1000


def test_closing_a_context_closes_its_objects():
    p, t, j, w = tube()
    c = deform.Context()
    skin = deform.Skin(c, p, j, w)
    c.close()
    with pytest.raises(ValueError, match="closed"):
        skin.run(np.zeros((2, 12)))


def test_docs_python_example(tmp_path, monkeypatch):
    """docs/python.md's example runs as written (in a scratch folder)."""
    import re
    doc = open(os.path.join(os.path.dirname(__file__), "..", "..", "..", "docs", "python.md")).read()
    code = re.search(r"```python\n(.*?)```", doc, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(code, "docs/python.md", "exec"), scope)
    assert scope["verts"].shape == (8, 7168, 3)
    m = deform.read_mesh(tmp_path / "elbow.ply")
    np.testing.assert_array_equal(m.positions, scope["verts"][-1])


def test_fit_skin_recovers_its_own_lbs(ctx):
    """Examples made by Skin (LBS) from known weights: fit_skin finds a rig
    that Skin poses back onto them (the transforms it returns, its weights)."""
    p, t, j, w = tube(rings=16)
    rng = np.random.default_rng(5)
    skin = deform.Skin(ctx, p, j, w)
    mats = [np.stack([rot_z(rng.uniform(-1, 1)), rot_z(rng.uniform(-1, 1), (0, 1, 0))]) for _ in range(8)]
    examples = np.stack([skin.run(m) for m in mats])
    # the alternation converges linearly: 300 iterations (it stops at about 170)
    tr, joints, weights, rep = deform.fit_skin(ctx, p, examples, bones=2, influences=2, iterations=300)
    assert rep["rms"] / rep["extent"] < 1e-6 and rep["iterations"] < 300, rep
    back = deform.Skin(ctx, p, joints, weights, joint_count=2)
    for e in range(8):
        assert np.abs(back.run(tr[e]) - examples[e]).max() < 1e-3
    with pytest.raises(deform.Error, match="bones"):
        deform.fit_skin(ctx, p, examples, bones=0)
