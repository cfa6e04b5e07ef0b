"""libdeform from Python: numpy arrays in and out of the same kernels and
reference path the C library runs (docs/python.md).

Arrays are float32 (indices uint32 / uint16) and C-contiguous; anything
else is converted once, and a wrong shape raises ValueError naming the
argument. Every library failure raises deform.Error with the status and
the library's message. Objects free their handles on close(), on `with`
exit, or when collected; closing a Context closes what was made from it.

    import deform
    with deform.Context() as ctx:
        g = deform.Gltf(ctx, "Fox.glb")
        g.animate("Run", 0.5)
        g.pose("dqs")
        g.write("fox_run.glb")
"""
import weakref

import numpy as np

from ._ffi import CONSTANTS, ffi, lib

__all__ = ["Error", "devices", "Context", "Skin", "Blendshapes", "Rig", "Mesh", "read_mesh", "write_mesh", "Arap",
           "LaplacianEdit", "Rbf", "Psd", "Pca", "Body", "Face", "Gltf", "GltfWriter", "weights",
           "prune_weights", "fit_skin", "Geodesic", "Bake", "CONSTANTS", "version"]

version = "%d.%d.%d" % (CONSTANTS["DF_VERSION_MAJOR"], CONSTANTS["DF_VERSION_MINOR"], CONSTANTS["DF_VERSION_PATCH"])


class Error(Exception):
    """A libdeform call failed: .status (int), .name ("DF_ERR_IO") and .message."""

    def __init__(self, status, message):
        self.status = int(status)
        self.name = ffi.string(lib.df_status_string(status)).decode()
        self.message = message
        super().__init__("%s: %s" % (self.name, message))


def _check(status, ctx_ptr=ffi.NULL):
    if status != lib.DF_OK:
        raise Error(status, ffi.string(lib.df_last_error(ctx_ptr)).decode("utf-8", "replace"))


def _enum(prefix, value, names):
    if isinstance(value, int):
        return value
    key = str(value).lower()
    if key not in names:
        raise ValueError("%s must be one of %s, not %r" % (prefix, ", ".join(names), value))
    return names[key]


_METHODS = {"lbs": lib.DF_SKIN_LBS, "dqs": lib.DF_SKIN_DQS, "cor": lib.DF_SKIN_COR, "dm": lib.DF_SKIN_DM,
            "ddm": lib.DF_SKIN_DDM}
_SMOOTH = {"uniform": lib.DF_SMOOTH_UNIFORM, "cotan": lib.DF_SMOOTH_COTAN}


def _array(value, name, dtype, tail, optional=False):
    """value as a C-contiguous array of dtype whose trailing dimensions are
    `tail` (None: any; -1 entries: any size); leading ones are kept."""
    if value is None:
        if optional:
            return None
        raise ValueError("%s is required" % name)
    a = np.ascontiguousarray(value, dtype=dtype)
    if tail is not None:
        if a.ndim < len(tail) or any(t >= 0 and s != t for s, t in zip(a.shape[a.ndim - len(tail):], tail)):
            want = "(..., %s)" % ", ".join("n" if t < 0 else str(t) for t in tail) if tail else "a scalar"
            raise ValueError("%s has shape %s, expected %s" % (name, a.shape, want))
    return a


class _Keep:
    """Keeps arrays (and their cffi buffers) alive across one call."""

    def __init__(self):
        self.items = []

    def ptr(self, a, ctype="void *"):
        if a is None:
            return ffi.NULL
        b = ffi.from_buffer(ctype.replace(" *", "[]"), a) if ctype != "void *" else ffi.from_buffer(a)
        self.items.append((a, b))
        return b

    def view(self, cview, a):
        cview.data = self.ptr(a)
        cview.size = 0 if a is None else a.nbytes
        cview.stride = 0


class _Closing:
    """close() at the end of a with block and when collected."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


class _Handle(_Closing):
    """One library object: its pointer, its destroy call, its context."""
    _destroy = None

    def __init__(self, ctx, ptr):
        self._ctx = ctx
        self._ptr = ptr
        if ctx is not None:
            ctx._children.add(self)

    @property
    def _cptr(self):
        return self._ctx._ptr if self._ctx is not None else ffi.NULL

    def _call(self, status):
        _check(status, self._cptr)

    def _live(self):
        if self._ptr is None:
            raise ValueError("%s is closed" % type(self).__name__)
        return self._ptr

    def close(self):
        if self._ptr is not None:
            type(self)._destroy(self._ptr)
            self._ptr = None


def devices(device=None):
    """Every OpenCL device (platform then device order) as dicts; "chosen"
    marks the one a Context(device=device) would use. [] without OpenCL."""
    count = ffi.new("uint32_t *")
    _check(lib.df_device_list(ffi.NULL, ffi.NULL, 0, count))
    out = ffi.new("df_device_info[]", max(1, count[0]))
    spec = ffi.new("char[]", device.encode()) if device else ffi.NULL
    _check(lib.df_device_list(spec, out, count[0], count))
    text = lambda c: ffi.string(c).decode("utf-8", "replace")  # noqa: E731
    return [{"id": "%d:%d" % (d.platform, d.device), "platform": text(d.platform_name), "name": text(d.name),
             "version": text(d.version), "type": "gpu" if d.gpu else "cpu" if d.cpu else "accelerator",
             "compute_units": d.compute_units, "global_mem_bytes": d.global_mem_bytes, "fp64": bool(d.fp64),
             "chosen": bool(d.chosen)} for d in out[0:count[0]]]


class Context(_Closing):
    """A backend and device: backend "auto" | "opencl" | "reference";
    device "P:D" or a name substring (default DF_DEVICE, else the first GPU,
    else the first CPU); check=True compares every kernel with the reference."""

    def __init__(self, backend="auto", device=None, check=False, quiet=True):
        opts = ffi.new("df_context_options *")
        opts.backend = _enum("backend", backend, {"auto": lib.DF_BACKEND_AUTO, "opencl": lib.DF_BACKEND_OPENCL,
                                                  "reference": lib.DF_BACKEND_REFERENCE})
        dev = ffi.new("char[]", device.encode()) if device else ffi.NULL
        opts.device = dev
        opts.flags = (lib.DF_CONTEXT_CHECK if check else 0) | (lib.DF_CONTEXT_QUIET if quiet else 0)
        out = ffi.new("df_context **")
        _check(lib.df_context_create(opts, out))
        self._ptr = out[0]
        self._children = weakref.WeakSet()
        info = ffi.new("df_context_info *")
        _check(lib.df_context_get_info(self._ptr, info), self._ptr)
        self.backend = "opencl" if info.backend == lib.DF_BACKEND_OPENCL else "reference"
        self.device_name = ffi.string(info.device_name).decode("utf-8", "replace")
        self.check = bool(info.flags & lib.DF_CONTEXT_CHECK)

    def close(self):
        if self._ptr is not None:
            for child in list(self._children):
                child.close()
            lib.df_context_destroy(self._ptr)
            self._ptr = None

    def __repr__(self):
        return "deform.Context(%s: %s)" % (self.backend, self.device_name)


def _skin_desc(keep, d, positions, joints, weights, joint_count, normals=None, tangents=None, centers=None):
    p = _array(positions, "positions", np.float32, (3,))
    n = p.shape[0] if p.ndim == 2 else -1
    if p.ndim != 2:
        raise ValueError("positions has shape %s, expected (n, 3)" % (p.shape,))
    j = _array(joints, "joints", np.uint16, None)
    w = _array(weights, "weights", np.float32, None)
    if j.ndim == 1:
        j = j.reshape(n, 1)
    if w.ndim == 1:
        w = w.reshape(n, 1)
    if j.shape != w.shape or j.shape[0] != n:
        raise ValueError("joints %s and weights %s must both be (%d, influences)" % (j.shape, w.shape, n))
    d.vertex_count = n
    d.influences = j.shape[1]
    d.joint_count = int(joint_count) if joint_count is not None else int(np.max(joints)) + 1
    keep.view(d.positions, p)
    keep.view(d.joints, j)
    keep.view(d.weights, w)
    keep.view(d.normals, _array(normals, "normals", np.float32, (n, 3), True))
    keep.view(d.tangents, _array(tangents, "tangents", np.float32, (n, 4), True))
    if centers is not None and hasattr(d, "centers"):
        keep.view(d.centers, _array(centers, "centers", np.float32, (n, 3)))
    return n, d.joint_count


def _matrices(value, joint_count, name="matrices", batch=None):
    """(J, 3, 4) / (J, 12) / (J, 4, 4) joint transforms as J x 12 floats."""
    m = np.asarray(value, dtype=np.float32)
    if m.shape[-2:] == (4, 4):
        m = m[..., :3, :]
    m = np.ascontiguousarray(m).reshape(-1, 12) if m.size % 12 == 0 else None
    want = joint_count * (batch or 1)
    if m is None or m.shape[0] != want:
        raise ValueError("%s must hold %d joint matrices (3x4, 4x4 or 12 floats each)" % (name, want))
    return m


class Skin(_Handle):
    """A skinned mesh: rest positions (n, 3), joints / weights (n, k), and a
    method "lbs" | "dqs" | "cor" | "dm" | "ddm" (cor needs centers or
    cor_centers(); dm / ddm need delta_mush() / direct_delta_mush())."""
    _destroy = lib.df_skin_destroy

    def __init__(self, ctx, positions, joints, weights, joint_count=None, normals=None, tangents=None,
                 method="lbs", centers=None):
        keep = _Keep()
        d = ffi.new("df_skin_desc *")
        self.vertex_count, self.joint_count = _skin_desc(keep, d, positions, joints, weights, joint_count, normals,
                                                         tangents, centers)
        d.method = _enum("method", method, _METHODS)
        self.has_normals, self.has_tangents = normals is not None, tangents is not None
        out = ffi.new("df_skin **")
        _check(lib.df_skin_create(ctx._ptr, d, out), ctx._ptr)
        super().__init__(ctx, out[0])

    def run(self, matrices, normals=False, tangents=False):
        """Posed positions (n, 3) for joint_count transforms; with normals /
        tangents, a tuple that adds them."""
        keep = _Keep()
        inp = ffi.new("df_skin_input *")
        keep.view(inp.joint_matrices, _matrices(matrices, self.joint_count))
        n = self.vertex_count
        pos = np.empty((n, 3), np.float32)
        nrm = np.empty((n, 3), np.float32) if normals else None
        tan = np.empty((n, 4), np.float32) if tangents else None
        out = ffi.new("df_skin_output *")
        keep.view(out.positions, pos)
        keep.view(out.normals, nrm)
        keep.view(out.tangents, tan)
        self._call(lib.df_skin_run(self._live(), inp, out))
        return tuple(x for x in (pos, nrm, tan) if x is not None) if (normals or tangents) else pos

    def set_method(self, method):
        self._call(lib.df_skin_set_method(self._live(), _enum("method", method, _METHODS)))

    def cor_centers(self, triangles, sigma=0.0, epsilon=0.0):
        """Optimised centers of rotation (n, 3), kept for method "cor"."""
        keep = _Keep()
        t = _array(triangles, "triangles", np.uint32, (3,))
        d = ffi.new("df_cor_desc *")
        d.triangle_count = t.shape[0]
        keep.view(d.triangles, t)
        d.sigma, d.epsilon = sigma, epsilon
        c = np.empty((self.vertex_count, 3), np.float32)
        rep = ffi.new("df_cor_report *")
        self._call(lib.df_skin_cor_centers(self._live(), d, keep.ptr(c, "float *"), rep))
        return c

    def set_centers(self, centers):
        keep = _Keep()
        v = ffi.new("df_view *")
        keep.view(v, _array(centers, "centers", np.float32, (self.vertex_count, 3)))
        self._call(lib.df_skin_set_centers(self._live(), v[0]))

    def delta_mush(self, triangles, iterations=0, step=0.0, weights="uniform"):
        keep = _Keep()
        t = _array(triangles, "triangles", np.uint32, (3,))
        d = ffi.new("df_dm_desc *")
        d.triangle_count = t.shape[0]
        keep.view(d.triangles, t)
        d.iterations, d.step, d.weights = iterations, step, _enum("weights", weights, _SMOOTH)
        rep = ffi.new("df_dm_report *")
        self._call(lib.df_skin_delta_mush(self._live(), d, rep))
        return {"degenerate_frames": rep.degenerate_frames, "clamped_rows": rep.clamped_rows,
                "max_delta": rep.max_delta, "ms": rep.ms}

    def direct_delta_mush(self, triangles, iterations=0, lam=0.0, kappa=0.0, alpha=0.0, influences=0,
                          weights="uniform"):
        keep = _Keep()
        t = _array(triangles, "triangles", np.uint32, (3,))
        d = ffi.new("df_ddm_desc *")
        d.triangle_count = t.shape[0]
        keep.view(d.triangles, t)
        d.iterations, d.kappa, d.alpha, d.influences = iterations, kappa, alpha, influences
        setattr(d, "lambda", lam)
        d.weights = _enum("weights", weights, _SMOOTH)
        rep = ffi.new("df_ddm_report *")
        self._call(lib.df_skin_direct_delta_mush(self._live(), d, rep))
        return {"max_dropped": rep.max_dropped, "sweeps": rep.sweeps, "ms": rep.ms}

    @property
    def info(self):
        i = ffi.new("df_skin_info *")
        self._call(lib.df_skin_get_info(self._live(), i))
        return {"vertex_count": i.vertex_count, "influences": i.influences, "joint_count": i.joint_count,
                "renormalized_vertices": i.renormalized_vertices, "last_run_ms": i.last_run_ms,
                "last_kernel_ms": i.last_kernel_ms}


class Blendshapes(_Handle):
    """base (n, 3) + sum_t w_t targets[t] (dense deltas, (T, n, 3))."""
    _destroy = lib.df_blendshapes_destroy

    def __init__(self, ctx, base, targets, base_normals=None, target_normals=None):
        keep = _Keep()
        b = _array(base, "base", np.float32, (3,))
        n = b.shape[0]
        t = _array(targets, "targets", np.float32, (n, 3))
        tn = _array(target_normals, "target_normals", np.float32, t.shape, True)
        ts = ffi.new("df_blendshape_target[]", max(1, t.shape[0]))
        for k in range(t.shape[0]):
            ts[k].positions = keep.ptr(t[k], "float *")
            ts[k].normals = keep.ptr(tn[k], "float *") if tn is not None else ffi.NULL
        d = ffi.new("df_blendshapes_desc *")
        d.vertex_count, d.target_count = n, t.shape[0]
        d.base_positions = keep.ptr(b, "float *")
        d.base_normals = keep.ptr(_array(base_normals, "base_normals", np.float32, (n, 3), True), "float *")
        d.targets = ts
        out = ffi.new("df_blendshapes **")
        _check(lib.df_blendshapes_create(ctx._ptr, d, out), ctx._ptr)
        super().__init__(ctx, out[0])
        self.vertex_count, self.target_count, self.has_normals = n, t.shape[0], base_normals is not None

    def run(self, weights, normals=False):
        keep = _Keep()
        w = _array(weights, "weights", np.float32, (self.target_count,))
        inp = ffi.new("df_blendshapes_input *")
        keep.view(inp.weights, w)
        pos = np.empty((self.vertex_count, 3), np.float32)
        nrm = np.empty((self.vertex_count, 3), np.float32) if normals else None
        out = ffi.new("df_blendshapes_output *")
        keep.view(out.positions, pos)
        keep.view(out.normals, nrm)
        self._call(lib.df_blendshapes_run(self._live(), inp, out))
        return (pos, nrm) if normals else pos


class Rig(_Handle):
    """Morph targets then skinning, fused, for batches of characters."""
    _destroy = lib.df_rig_destroy

    def __init__(self, ctx, positions, joints, weights, joint_count=None, targets=None, normals=None,
                 target_normals=None):
        keep = _Keep()
        d = ffi.new("df_rig_desc *")
        n, self.joint_count = _skin_desc(keep, d.skin, positions, joints, weights, joint_count, normals)
        t = _array(targets if targets is not None else np.zeros((0, n, 3)), "targets", np.float32, (n, 3))
        d.target_count = t.shape[0]
        d.target_positions = keep.ptr(t, "float *") if t.shape[0] else ffi.NULL
        d.target_normals = keep.ptr(_array(target_normals, "target_normals", np.float32, t.shape, True), "float *")
        out = ffi.new("df_rig **")
        _check(lib.df_rig_create(ctx._ptr, d, out), ctx._ptr)
        super().__init__(ctx, out[0])
        self.vertex_count, self.target_count = n, t.shape[0]

    def run(self, matrices, target_weights=None, method="lbs"):
        """matrices (B, J, 3|4, 4) and target_weights (B, T): positions (B, n, 3)."""
        keep = _Keep()
        m = np.asarray(matrices, np.float32)
        batch = m.size // (12 * self.joint_count) if m.shape[-2:] != (4, 4) else m.size // (16 * self.joint_count)
        m = _matrices(m, self.joint_count, batch=max(batch, 1))
        batch = m.shape[0] // self.joint_count
        inp = ffi.new("df_rig_input *")
        inp.count = batch
        keep.view(inp.joint_matrices, m)
        if self.target_count:
            w = _array(target_weights if target_weights is not None else np.zeros((batch, self.target_count)),
                       "target_weights", np.float32, (batch, self.target_count)) if np.ndim(target_weights) != 1 \
                else _array(target_weights, "target_weights", np.float32, (self.target_count,)).reshape(1, -1)
            keep.view(inp.target_weights, w)
        pos = np.empty((batch, self.vertex_count, 3), np.float32)
        out = ffi.new("df_rig_output *")
        keep.view(out.positions, pos)
        meth = _enum("method", method, _METHODS)
        st = lib.df_rig_run(self._live(), inp, out) if meth == lib.DF_SKIN_LBS else \
            lib.df_rig_run_unfused(self._live(), inp, out, meth)
        self._call(st)
        return pos


class Mesh:
    """positions (n, 3) float32, faces as offsets (f + 1,) and indices (uint32),
    normals (n, 3) or None. triangles: (f, 3) when every face is one."""

    def __init__(self, positions, triangles=None, offsets=None, indices=None, normals=None):
        self.positions = _array(positions, "positions", np.float32, (3,))
        if triangles is not None:
            t = _array(triangles, "triangles", np.uint32, (3,))
            indices = t.reshape(-1)
            offsets = np.arange(0, 3 * t.shape[0] + 1, 3, dtype=np.uint32)
        self.offsets = _array(offsets if offsets is not None else [0], "offsets", np.uint32, None)
        self.indices = _array(indices if indices is not None else [], "indices", np.uint32, None)
        self.normals = _array(normals, "normals", np.float32, (self.positions.shape[0], 3), True)

    @property
    def triangles(self):
        if np.any(np.diff(self.offsets) != 3):
            raise ValueError("the mesh has faces that are not triangles (read it with triangulate=True)")
        return self.indices.reshape(-1, 3)

    def _c(self, keep):
        m = ffi.new("df_mesh *")
        m.vertex_count, m.face_count = self.positions.shape[0], self.offsets.shape[0] - 1
        m.positions = keep.ptr(self.positions, "float *")
        m.normals = keep.ptr(self.normals, "float *")
        m.face_offsets = keep.ptr(self.offsets, "uint32_t *")
        m.face_indices = keep.ptr(self.indices, "uint32_t *")
        # a struct's pointer field does not keep what it points to alive:
        # without this, d.mesh = mesh._c(keep) left d.mesh dangling
        keep.items.append((self, m))
        return m

    @classmethod
    def _take(cls, m):
        """Copies a library-made df_mesh into numpy and frees it."""
        try:
            n, f = m.vertex_count, m.face_count
            pos = np.frombuffer(ffi.buffer(m.positions, n * 12), np.float32).reshape(n, 3).copy()
            nrm = np.frombuffer(ffi.buffer(m.normals, n * 12), np.float32).reshape(n, 3).copy() if m.normals else None
            off = np.frombuffer(ffi.buffer(m.face_offsets, (f + 1) * 4), np.uint32).copy()
            idx = np.frombuffer(ffi.buffer(m.face_indices, int(off[-1]) * 4), np.uint32).copy() if off[-1] else \
                np.zeros(0, np.uint32)
        finally:
            lib.df_mesh_free(m)
        return cls(pos, offsets=off, indices=idx, normals=nrm)


def _mesh(positions_or_mesh, triangles=None):
    return positions_or_mesh if isinstance(positions_or_mesh, Mesh) else Mesh(positions_or_mesh, triangles)


def read_mesh(path, triangulate=False, weld=False, ctx=None):
    """An OBJ / OFF / PLY / STL file as a Mesh."""
    m = ffi.new("df_mesh *")
    flags = (lib.DF_MESH_TRIANGULATE if triangulate else 0) | (lib.DF_MESH_WELD if weld else 0)
    cp = ctx._ptr if ctx else ffi.NULL
    _check(lib.df_mesh_read(cp, str(path).encode(), flags, m, ffi.NULL), cp)
    return Mesh._take(m)


def write_mesh(path, mesh, triangles=None, binary=False, ctx=None):
    """Writes a Mesh (or positions + triangles) as OBJ / OFF / PLY / STL, atomically."""
    keep = _Keep()
    cp = ctx._ptr if ctx else ffi.NULL
    _check(lib.df_mesh_write(cp, str(path).encode(), _mesh(mesh, triangles)._c(keep),
                             lib.DF_MESH_BINARY if binary else 0), cp)


class _Solver(_Handle):
    """ARAP and Laplacian editing: a mesh, handle vertices, targets per run."""

    @staticmethod
    def _desc(ctype, positions, triangles, handles):
        keep = _Keep()
        mesh = _mesh(positions, triangles)
        h = _array(handles, "handles", np.uint32, None).reshape(-1)
        d = ffi.new(ctype + " *")
        d.mesh = mesh._c(keep)
        d.handles, d.handle_count = keep.ptr(h, "uint32_t *"), h.shape[0]
        return keep, d, mesh.positions.shape[0], h.shape[0]

    def _targets_run(self, fn, out_type, targets, report_fields):
        keep = _Keep()
        inp = ffi.new(out_type.replace("output", "input") + " *")
        keep.view(inp.targets, _array(targets, "targets", np.float32, (self.handle_count, 3)))
        pos = np.empty((self.vertex_count, 3), np.float32)
        out = ffi.new(out_type + " *")
        keep.view(out.positions, pos)
        rep = ffi.new(out_type.replace("output", "report") + " *")
        out.report = rep
        self._call(fn(self._live(), inp, out))
        self.report = {k: getattr(rep, k) for k in report_fields}
        return pos


class Arap(_Solver):
    """As-rigid-as-possible editing: mesh (positions, triangles), handle
    vertex indices; run(targets (h, 3)) gives the edited positions."""
    _destroy = lib.df_arap_destroy

    def __init__(self, ctx, positions, triangles, handles, energy="spokes", iterations=0, energy_tolerance=0.0,
                 max_iterations=0, preconditioner="multigrid"):
        keep, d, n, hc = self._desc("df_arap_desc", positions, triangles, handles)
        d.options.energy = _enum("energy", energy, {"spokes": lib.DF_ARAP_SPOKES,
                                                    "spokes_and_rims": lib.DF_ARAP_SPOKES_AND_RIMS})
        d.options.iterations, d.options.energy_tolerance, d.options.max_iterations = iterations, energy_tolerance, \
            max_iterations
        d.options.preconditioner = _enum("preconditioner", preconditioner, {
            "multigrid": lib.DF_PRECONDITIONER_MULTIGRID, "none": lib.DF_PRECONDITIONER_NONE,
            "jacobi": lib.DF_PRECONDITIONER_JACOBI})
        out = ffi.new("df_arap **")
        _check(lib.df_arap_create(ctx._ptr, d, out), ctx._ptr)
        super().__init__(ctx, out[0])
        self.vertex_count, self.handle_count, self.report = n, hc, None

    def run(self, targets):
        return self._targets_run(lib.df_arap_run, "df_arap_output", targets,
                                 ("iterations", "converged", "cg_iterations", "initial_energy", "energy"))

    def reset(self):
        self._call(lib.df_arap_reset(self._live()))


class LaplacianEdit(_Solver):
    """Laplacian surface editing: laplacian "uniform" | "cotan", mode
    "naive" | "rotation_invariant", soft_weight 0 for hard handles."""
    _destroy = lib.df_lapedit_destroy

    def __init__(self, ctx, positions, triangles, handles, laplacian="uniform", mode="naive", soft_weight=0.0):
        keep, d, n, hc = self._desc("df_lapedit_desc", positions, triangles, handles)
        d.options.laplacian = _enum("laplacian", laplacian, {"uniform": lib.DF_LAPLACIAN_UNIFORM,
                                                             "cotan": lib.DF_LAPLACIAN_COTAN})
        d.options.mode = _enum("mode", mode, {"naive": lib.DF_LAPEDIT_NAIVE,
                                              "rotation_invariant": lib.DF_LAPEDIT_ROTATION_INVARIANT})
        d.options.soft_weight = soft_weight
        out = ffi.new("df_lapedit **")
        _check(lib.df_lapedit_create(ctx._ptr, d, out), ctx._ptr)
        super().__init__(ctx, out[0])
        self.vertex_count, self.handle_count, self.report = n, hc, None

    def run(self, targets):
        return self._targets_run(lib.df_lapedit_run, "df_lapedit_output", targets,
                                 ("cg_iterations", "residual", "solve_ms", "unknowns"))


_RBF_KERNELS = {"gaussian": lib.DF_RBF_GAUSSIAN, "inverse_multiquadric": lib.DF_RBF_INVERSE_MULTIQUADRIC,
                "polyharmonic": lib.DF_RBF_POLYHARMONIC, "polyharmonic_log": lib.DF_RBF_POLYHARMONIC_LOG,
                "thin_plate": lib.DF_RBF_POLYHARMONIC_LOG}
_RBF_TAILS = {"none": lib.DF_RBF_TAIL_NONE, "constant": lib.DF_RBF_TAIL_CONSTANT, "linear": lib.DF_RBF_TAIL_LINEAR}


class Rbf(_Handle):
    """Fits s(x) through centers (c, dim) -> values (c, m); rbf(queries) -> (q, m)."""
    _destroy = lib.df_rbf_destroy

    def __init__(self, ctx, centers, values, kernel="gaussian", shape=1.0, power=0, tail="none", smoothing=0.0):
        keep = _Keep()
        c = _array(centers, "centers", np.float32, (-1,))
        c = c.reshape(-1, 1) if c.ndim == 1 else c
        v = _array(values, "values", np.float32, None)
        v = v.reshape(c.shape[0], -1)
        kernel = "thin_plate" if kernel == "thin_plate" else kernel
        d = ffi.new("df_rbf_desc *")
        d.dim, d.outputs, d.center_count = c.shape[1], v.shape[1], c.shape[0]
        d.centers, d.values = keep.ptr(c, "float *"), keep.ptr(v, "float *")
        d.kernel = _enum("kernel", kernel, _RBF_KERNELS)
        d.shape, d.tail, d.smoothing = shape, _enum("tail", tail, _RBF_TAILS), smoothing
        d.power = power if power or kernel != "thin_plate" else 2
        out = ffi.new("df_rbf **")
        _check(lib.df_rbf_fit(ctx._ptr, d, out), ctx._ptr)
        super().__init__(ctx, out[0])
        self.dim, self.outputs = c.shape[1], v.shape[1]

    def __call__(self, queries):
        keep = _Keep()
        q = _array(queries, "queries", np.float32, None).reshape(-1, self.dim)
        inp = ffi.new("df_rbf_input *")
        inp.count = q.shape[0]
        keep.view(inp.queries, q)
        v = np.empty((q.shape[0], self.outputs), np.float32)
        out = ffi.new("df_rbf_output *")
        keep.view(out.values, v)
        self._call(lib.df_rbf_run(self._live(), inp, out))
        return v

    @property
    def info(self):
        i = ffi.new("df_rbf_info *")
        self._call(lib.df_rbf_get_info(self._live(), i))
        return {"rcond": i.rcond, "eval_condition": i.eval_condition, "fit_ms": i.fit_ms}


class Psd(_Handle):
    """Pose-space deformation: correctives (e, n, 3) at example rotations
    (e, d, 4) of driver joints, interpolated by RBF and skinned."""
    _destroy = lib.df_psd_destroy

    def __init__(self, ctx, positions, joints, weights, drivers, example_rotations, correctives, joint_count=None,
                 kernel="gaussian", shape=0.0, power=0, tail="none", mode="per_shape"):
        keep = _Keep()
        d = ffi.new("df_psd_desc *")
        n, self.joint_count = _skin_desc(keep, d.skin, positions, joints, weights, joint_count)
        dr = _array(drivers, "drivers", np.uint32, None).reshape(-1)
        r = _array(example_rotations, "example_rotations", np.float32, (dr.shape[0], 4))
        e = r.size // (4 * dr.shape[0])
        c = _array(correctives, "correctives", np.float32, (e, n, 3))
        d.driver_count, d.drivers = dr.shape[0], keep.ptr(dr, "uint32_t *")
        d.example_count, d.example_rotations, d.correctives = e, keep.ptr(r, "float *"), keep.ptr(c, "float *")
        d.kernel, d.shape, d.power = _enum("kernel", kernel, _RBF_KERNELS), shape, power
        d.tail = _enum("tail", tail, _RBF_TAILS)
        d.mode = _enum("mode", mode, {"per_shape": lib.DF_PSD_PER_SHAPE, "per_vertex": lib.DF_PSD_PER_VERTEX})
        out = ffi.new("df_psd **")
        _check(lib.df_psd_create(ctx._ptr, d, out), ctx._ptr)
        super().__init__(ctx, out[0])
        self.vertex_count, self.driver_count, self.example_count = n, dr.shape[0], e

    def run(self, driver_rotations, matrices):
        keep = _Keep()
        inp = ffi.new("df_psd_input *")
        keep.view(inp.driver_rotations, _array(driver_rotations, "driver_rotations", np.float32, (self.driver_count, 4)))
        keep.view(inp.joint_matrices, _matrices(matrices, self.joint_count))
        pos = np.empty((self.vertex_count, 3), np.float32)
        out = ffi.new("df_psd_output *")
        keep.view(out.positions, pos)
        self._call(lib.df_psd_run(self._live(), inp, out))
        return pos


class Pca(_Handle):
    """A PCA shape space of examples (count, dim): mean, basis, variances;
    run(coefficients) -> shape, project(shape) -> coefficients."""
    _destroy = lib.df_pca_destroy

    def __init__(self, ctx, examples):
        keep = _Keep()
        x = _array(examples, "examples", np.float32, None)
        x = x.reshape(x.shape[0], -1)
        d = ffi.new("df_pca_desc *")
        d.examples, d.count, d.dim = keep.ptr(x, "float *"), x.shape[0], x.shape[1]
        out = ffi.new("df_pca **")
        _check(lib.df_pca_fit(ctx._ptr, d, out), ctx._ptr)
        super().__init__(ctx, out[0])
        i = ffi.new("df_pca_info *")
        self._call(lib.df_pca_get_info(self._ptr, i))
        self.dim, self.components = i.dim, i.components
        self.mean = np.frombuffer(ffi.buffer(i.mean, 4 * i.dim), np.float32).copy()
        self.basis = np.frombuffer(ffi.buffer(i.basis, 4 * i.dim * i.components), np.float32).reshape(
            i.components, i.dim).copy()
        self.variances = np.frombuffer(ffi.buffer(i.variances, 8 * i.components), np.float64).copy()

    def run(self, coefficients):
        keep = _Keep()
        c = _array(coefficients, "coefficients", np.float32, None).reshape(-1)
        inp = ffi.new("df_pca_input *")
        inp.count = c.shape[0]
        keep.view(inp.coefficients, c)
        s = np.empty(self.dim, np.float32)
        out = ffi.new("df_pca_output *")
        keep.view(out.shape, s)
        self._call(lib.df_pca_run(self._live(), inp, out))
        return s

    def project(self, shape, count=None):
        keep = _Keep()
        count = self.components if count is None else count
        v = ffi.new("df_view *")
        keep.view(v, _array(shape, "shape", np.float32, None).reshape(-1))
        c = np.empty(count, np.float32)
        o = ffi.new("df_view_mut *")
        keep.view(o, c)
        self._call(lib.df_pca_project(self._live(), v, count, o))
        return c


class Body(_Handle):
    """An SMPL-style body: Body(ctx, "m.dfbody") or Body(ctx, synthetic=True).
    run(betas (B, S), poses (B, J, 3), translations (B, 3)) -> (B, n, 3)."""
    _destroy = lib.df_body_destroy

    def __init__(self, ctx, path=None, synthetic=False, rings=0, segments=0, shape_count=0):
        out = ffi.new("df_body **")
        if synthetic:
            o = ffi.new("df_body_synthetic_options *")
            o.rings, o.segments, o.shape_count = rings, segments, shape_count
            _check(lib.df_body_synthetic(ctx._ptr, o, out), ctx._ptr)
        else:
            _check(lib.df_body_read(ctx._ptr, str(path).encode(), out), ctx._ptr)
        super().__init__(ctx, out[0])
        i = ffi.new("df_body_info *")
        self._call(lib.df_body_get_info(self._ptr, i))
        self.vertex_count, self.joint_count, self.shape_count = i.vertex_count, i.joint_count, i.shape_count
        self.faces = np.frombuffer(ffi.buffer(i.faces, 12 * i.face_count), np.uint32).reshape(-1, 3).copy()
        self.parents = np.frombuffer(ffi.buffer(i.parents, 4 * i.joint_count), np.int32).copy()

    def run(self, betas=None, poses=None, translations=None, method="lbs", joints=False):
        keep = _Keep()
        batch = 1
        b = _array(betas, "betas", np.float32, (self.shape_count,), True)
        p = _array(poses, "poses", np.float32, (self.joint_count, 3), True)
        t = _array(translations, "translations", np.float32, (3,), True)
        for a, per in ((b, self.shape_count), (p, 3 * self.joint_count), (t, 3)):
            if a is not None and per:
                batch = max(batch, a.size // per)
        inp = ffi.new("df_body_input *")
        inp.count = batch
        keep.view(inp.betas, b)
        keep.view(inp.poses, p)
        keep.view(inp.translations, t)
        inp.method = _enum("method", method, _METHODS)
        pos = np.empty((batch, self.vertex_count, 3), np.float32)
        jts = np.empty((batch, self.joint_count, 3), np.float32) if joints else None
        out = ffi.new("df_body_output *")
        keep.view(out.positions, pos)
        keep.view(out.joints, jts)
        self._call(lib.df_body_run(self._live(), inp, out))
        squeeze = (lambda a: a[0]) if all(a is None or a.ndim <= 2 for a in (b, t)) and (p is None or p.ndim == 2) \
            else (lambda a: a)
        return (squeeze(pos), squeeze(jts)) if joints else squeeze(pos)

    def write(self, path):
        self._call(lib.df_body_write(self._live(), str(path).encode()))


class Face(_Handle):
    """A facial rig (identity + expression blendshapes): Face(ctx, gltf, draw)
    from a glTF's morph targets, or Face.synthetic(ctx, resolution, identities)."""
    _destroy = lib.df_face_destroy

    def __init__(self, ctx, gltf=None, draw=0, _ptr=None):
        if _ptr is None:
            out = ffi.new("df_face **")
            _check(lib.df_face_from_gltf(ctx._ptr, gltf._live(), draw, out), ctx._ptr)
            _ptr = out[0]
        super().__init__(ctx, _ptr)
        i = ffi.new("df_face_info *")
        self._call(lib.df_face_get_info(self._ptr, i))
        self.vertex_count, self.identity_count, self.expression_count = i.vertex_count, i.identity_count, \
            i.expression_count
        self.expression_names = [ffi.string(i.expression_names[k]).decode() for k in range(i.expression_count)]

    @classmethod
    def synthetic(cls, ctx, resolution=48, identities=10):
        o = ffi.new("df_face_synthetic_options *")
        o.resolution, o.identity_count = resolution, identities
        out = ffi.new("df_face **")
        _check(lib.df_face_synthetic(ctx._ptr, o, out, ffi.NULL), ctx._ptr)
        return cls(ctx, _ptr=out[0])

    def run(self, identity=None, expression=None):
        keep = _Keep()
        inp = ffi.new("df_face_input *")
        keep.view(inp.identity, _array(identity, "identity", np.float32, (self.identity_count,), True))
        keep.view(inp.expression, _array(expression, "expression", np.float32, (self.expression_count,), True))
        pos = np.empty((self.vertex_count, 3), np.float32)
        out = ffi.new("df_face_output *")
        keep.view(out.positions, pos)
        self._call(lib.df_face_run(self._live(), inp, out))
        return pos

    def fit(self, target, landmarks=None, identity_regularization=0.0, expression_regularization=0.0,
            identity_bound=0.0, hold_identity=False):
        """(identity, expression, report) fitted to target points."""
        keep = _Keep()
        lm = _array(landmarks, "landmarks", np.uint32, None, True)
        y = _array(target, "target", np.float32, (lm.shape[0] if lm is not None else self.vertex_count, 3))
        o = ffi.new("df_face_fit_options *")
        o.landmarks = keep.ptr(lm.reshape(-1) if lm is not None else None, "uint32_t *")
        o.landmark_count = 0 if lm is None else lm.size
        o.identity_regularization, o.expression_regularization = identity_regularization, expression_regularization
        o.identity_bound = identity_bound
        o.flags = lib.DF_FACE_FIT_HOLD_IDENTITY if hold_identity else 0
        ident = np.zeros(self.identity_count, np.float32)
        expr = np.zeros(self.expression_count, np.float32)
        rep = ffi.new("df_face_fit_report *")
        self._call(lib.df_face_fit(self._live(), keep.ptr(y, "float *"), o, keep.ptr(ident, "float *"),
                                   keep.ptr(expr, "float *"), rep))
        return ident, expr, {"iterations": rep.iterations, "converged": bool(rep.converged), "rms": rep.rms}


class Gltf(_Handle):
    """A glTF 2.0 asset to pose: animate(name or index, seconds), pose(method),
    then posed_mesh(), write(path) (a static .glb / .gltf of the pose) or
    write_deformed(path, positions) (the asset itself, new geometry)."""
    _destroy = lib.df_gltf_destroy

    def __init__(self, ctx, path, allow_outside_paths=False):
        o = ffi.new("df_gltf_read_options *")
        o.flags = lib.DF_GLTF_ALLOW_OUTSIDE_PATHS if allow_outside_paths else 0
        out = ffi.new("df_gltf **")
        _check(lib.df_gltf_read_with(ctx._ptr, str(path).encode(), o, out), ctx._ptr)
        super().__init__(ctx, out[0])
        i = ffi.new("df_gltf_info *")
        self._call(lib.df_gltf_get_info(self._ptr, i))
        self.draw_count, self.vertex_count, self.triangle_count = i.draw_count, i.vertex_count, i.triangle_count
        self.animations = []
        for k in range(i.animation_count):
            a = ffi.new("df_gltf_animation_info *")
            self._call(lib.df_gltf_get_animation(self._ptr, k, a))
            self.animations.append((ffi.string(a.name).decode("utf-8", "replace"), a.start, a.end))
        self.warnings = [ffi.string(lib.df_gltf_warning(self._ptr, k)).decode("utf-8", "replace")
                         for k in range(i.warning_count)]

    def animate(self, animation, time):
        idx = ffi.new("uint32_t *")
        self._call(lib.df_gltf_find_animation(self._live(), str(animation).encode(), idx))
        self._call(lib.df_gltf_animate(self._ptr, idx[0], float(time)))

    def reset_pose(self):
        self._call(lib.df_gltf_reset_pose(self._live()))

    def pose(self, method="lbs"):
        self._call(lib.df_gltf_pose(self._live(), _enum("method", method, _METHODS)))

    def draw(self, k):
        """Draw k after the last pose: dict with positions (n, 3), normals, triangles."""
        d = ffi.new("df_gltf_draw *")
        self._call(lib.df_gltf_get_draw(self._live(), k, d))
        n, t = d.vertex_count, d.triangle_count
        arr = lambda p, count, dt, w: None if p == ffi.NULL else np.frombuffer(  # noqa: E731
            ffi.buffer(p, count * w * np.dtype(dt).itemsize), dt).reshape(count, w).copy()
        return {"node": d.node, "mesh": d.mesh, "skin": d.skin, "morph_targets": d.morph_targets,
                "positions": arr(d.positions, n, np.float32, 3), "normals": arr(d.normals, n, np.float32, 3),
                "triangles": arr(d.triangles, t, np.uint32, 3)}

    def posed_mesh(self):
        m = ffi.new("df_mesh *")
        self._call(lib.df_gltf_posed_mesh(self._live(), m))
        return Mesh._take(m)

    def write_deformed(self, path, positions, normals=None):
        """The asset as read, its drawn positions (and normals) replaced by
        world-space ones laid out as posed_mesh() gives them (taken back
        through the last pose); materials, textures, skins, animations kept."""
        keep = _Keep()
        p = _array(positions, "positions", np.float32, (self.vertex_count, 3))
        nr = _array(normals, "normals", np.float32, (self.vertex_count, 3), True)
        self._call(lib.df_gltf_write_deformed(self._live(), str(path).encode(), keep.ptr(p, "float *"),
                                              keep.ptr(nr, "float *")))

    def write(self, path):
        with GltfWriter(self._ctx) as w:
            w.add_frame(self, 0.0)
            w.write(path)


class GltfWriter(_Handle):
    """Collects posed frames of Gltf assets and writes one animated .glb / .gltf."""
    _destroy = lib.df_gltf_writer_destroy

    def __init__(self, ctx):
        out = ffi.new("df_gltf_writer **")
        _check(lib.df_gltf_writer_create(ctx._ptr, out), ctx._ptr)
        super().__init__(ctx, out[0])

    def add_frame(self, gltf, time):
        self._call(lib.df_gltf_writer_add_frame(self._live(), gltf._live(), float(time)))

    def write(self, path):
        self._call(lib.df_gltf_writer_write(self._live(), str(path).encode()))


_WEIGHTS = {"nearest": lib.DF_WEIGHTS_NEAREST, "idw": lib.DF_WEIGHTS_IDW, "harmonic": lib.DF_WEIGHTS_HARMONIC,
            "biharmonic": lib.DF_WEIGHTS_BIHARMONIC, "triharmonic": lib.DF_WEIGHTS_TRIHARMONIC,
            "bbw": lib.DF_WEIGHTS_BBW, "geodesic": lib.DF_WEIGHTS_GEODESIC}
_WEIGHTS_SOLVER = {"auto": lib.DF_WEIGHTS_SOLVER_AUTO, "direct": lib.DF_WEIGHTS_SOLVER_DIRECT,
                   "cg": lib.DF_WEIGHTS_SOLVER_CG}
_GEODESIC_BOUNDARY = {"average": lib.DF_GEODESIC_BOUNDARY_AVERAGE, "neumann": lib.DF_GEODESIC_BOUNDARY_NEUMANN}


class Geodesic(_Handle):
    """Heat-method geodesic distance on a triangle mesh, factored once:
    g(sources) -> (n,) distances to a vertex or a set of them;
    g.fields([set, set, ...]) -> (fields, n)."""
    _destroy = lib.df_geodesic_destroy

    def __init__(self, ctx, mesh, triangles=None, time_factor=0.0, boundary="average"):
        keep = _Keep()
        m = _mesh(mesh, triangles)
        d = ffi.new("df_geodesic_desc *")
        d.mesh, d.time_factor = m._c(keep), time_factor
        d.boundary = _enum("boundary", boundary, _GEODESIC_BOUNDARY)
        out = ffi.new("df_geodesic **")
        rep = ffi.new("df_geodesic_report *")
        _check(lib.df_geodesic_create(ctx._ptr, d, out, rep), ctx._ptr)
        super().__init__(ctx, out[0])
        self.vertex_count = m.positions.shape[0]
        self.report = {"time_step": rep.time_step, "mean_edge": rep.mean_edge,
                       "factor_nonzeros": rep.factor_nonzeros, "components": rep.components, "ms": rep.ms}

    def fields(self, source_sets):
        keep = _Keep()
        sets = [np.atleast_1d(np.asarray(s, dtype=np.int64)) for s in source_sets]
        for s in sets:
            if s.ndim != 1 or (s.size and (s.min() < 0 or s.max() >= 2**32)):
                raise ValueError("sources: each set is vertex indices")
        off = np.zeros(len(sets) + 1, np.uint32)
        off[1:] = np.cumsum([s.size for s in sets])
        src = np.ascontiguousarray(np.concatenate(sets) if sets else np.zeros(0), np.uint32)
        d = np.empty((len(sets), self.vertex_count), np.float32)
        self._call(lib.df_geodesic_run(self._live(), len(sets), keep.ptr(off, "uint32_t *"),
                                       keep.ptr(src, "uint32_t *"), keep.ptr(d, "float *"), ffi.NULL))
        return d

    def __call__(self, sources):
        return self.fields([sources])[0]


def weights(ctx, mesh, triangles=None, skeleton=None, points=None, method="bbw", power=0.0, tolerance=0.0,
            max_iterations=0, solver="auto"):
    """Skinning weights (n, handles) for a mesh from a skeleton file or
    point handles (h, 3); returns (weights, report). solver: "auto",
    "direct" (a sparse Cholesky factor) or "cg" (the backend's CG), for
    the k-harmonic methods and bbw."""
    keep = _Keep()
    m = _mesh(mesh, triangles)
    h = ffi.new("df_weight_handles *")
    if (skeleton is None) == (points is None):
        raise ValueError("give one of skeleton (a path) or points")
    if skeleton is not None:
        s = ffi.new("df_skeleton *")
        _check(lib.df_skeleton_read(ctx._ptr, str(skeleton).encode(), s), ctx._ptr)
        try:
            _check(lib.df_weight_handles_from_skeleton(ctx._ptr, s, h), ctx._ptr)
        finally:
            lib.df_skeleton_free(s)
    else:
        p = _array(points, "points", np.float32, (3,))
        _check(lib.df_weight_handles_from_points(ctx._ptr, keep.ptr(p, "float *"), p.shape[0], h), ctx._ptr)
    try:
        d = ffi.new("df_weights_desc *")
        d.mesh, d.handles = m._c(keep), h
        d.method = _enum("method", method, _WEIGHTS)
        d.power, d.tolerance, d.max_iterations = power, tolerance, max_iterations
        d.solver = _enum("solver", solver, _WEIGHTS_SOLVER)
        w = np.empty((m.positions.shape[0], h.handle_count), np.float32)
        rep = ffi.new("df_weights_report *")
        _check(lib.df_weights(ctx._ptr, d, keep.ptr(w, "float *"), rep), ctx._ptr)
    finally:
        lib.df_weight_handles_free(h)
    return w, {"partition_error": rep.partition_error, "min_weight": rep.min_weight,
               "max_weight": rep.max_weight, "ms": rep.ms, "energy": rep.energy,
               "solver_iterations": rep.solver_iterations, "solver_residual": rep.solver_residual}


def prune_weights(ctx, weights_, influences=4):
    """Dense weights (n, h) -> (joints (n, k) uint16, weights (n, k)), renormalised."""
    keep = _Keep()
    w = _array(weights_, "weights", np.float32, None)
    d = ffi.new("df_weights_prune_desc *")
    d.vertex_count, d.handle_count, d.weights, d.influences = w.shape[0], w.shape[1], keep.ptr(w, "float *"), influences
    j = np.empty((w.shape[0], influences), np.uint16)
    o = np.empty((w.shape[0], influences), np.float32)
    _check(lib.df_weights_prune(ctx._ptr, d, keep.ptr(j, "uint16_t *"), keep.ptr(o, "float *"), ffi.NULL), ctx._ptr)
    return j, o


def fit_skin(ctx, rest, examples, bones, influences=4, iterations=0, candidates=0):
    """Bones and weights from examples (SSDR): rest (n, 3), examples (e, n, 3).
    Returns (transforms (e, bones, 3, 4), joints (n, k), weights (n, k), report)."""
    keep = _Keep()
    r = _array(rest, "rest", np.float32, (3,))
    n = r.shape[0]
    x = _array(examples, "examples", np.float32, (n, 3))
    x = x.reshape(-1, n, 3)
    e = x.shape[0]
    d = ffi.new("df_fit_skin_desc *")
    d.vertex_count, d.example_count, d.bones, d.influences = n, e, bones, influences
    d.iterations, d.candidates = iterations, candidates
    d.rest, d.examples = keep.ptr(r, "float *"), keep.ptr(x, "float *")
    t = np.empty((e, bones, 3, 4), np.float32)
    j = np.empty((n, influences), np.uint16)
    w = np.empty((n, influences), np.float32)
    heads = np.empty((bones, 3), np.float32)
    rms, mx = np.empty(e, np.float32), np.empty(e, np.float32)
    o = ffi.new("df_fit_skin_output *")
    o.transforms, o.joints, o.weights = keep.ptr(t, "float *"), keep.ptr(j, "uint16_t *"), keep.ptr(w, "float *")
    o.heads, o.example_rms, o.example_max = keep.ptr(heads, "float *"), keep.ptr(rms, "float *"), keep.ptr(mx, "float *")
    rep = ffi.new("df_fit_skin_report *")
    _check(lib.df_fit_skin(ctx._ptr, d, o, rep), ctx._ptr)
    return t, j, w, {"iterations": rep.iterations, "rms": rep.rms, "max": rep.max, "extent": rep.extent,
                     "initial_rms": rep.initial_rms, "empty_bones": rep.empty_bones, "heads": heads,
                     "example_rms": rms, "example_max": mx, "ms": rep.ms,
                     "on_device": bool(rep.on_device)}


class Bake(_Handle):
    """A bake manifest (docs/bake.md): chunks, per-job checks, chunk runs."""
    _destroy = lib.df_bake_destroy

    def __init__(self, ctx, manifest, allow_outside_paths=False):
        out = ffi.new("df_bake **")
        _check(lib.df_bake_open(ctx._ptr, str(manifest).encode(),
                                lib.DF_BAKE_ALLOW_OUTSIDE_PATHS if allow_outside_paths else 0, out), ctx._ptr)
        super().__init__(ctx, out[0])
        i = ffi.new("df_bake_info *")
        self._call(lib.df_bake_get_info(self._ptr, i))
        self.job_count, self.chunk_count, self.frame_count = i.job_count, i.chunk_count, i.frame_count

    def chunk(self, k):
        """(job index, job name, first frame, frame count) of chunk k."""
        c = ffi.new("df_bake_chunk_info *")
        self._call(lib.df_bake_get_chunk(self._live(), k, c))
        return c.job, ffi.string(c.job_name).decode(), c.first_frame, c.frame_count

    def check_job(self, job):
        self._call(lib.df_bake_check_job(self._live(), job))

    def run_chunk(self, k):
        r = ffi.new("df_bake_report *")
        self._call(lib.df_bake_run_chunk(self._live(), k, r))
        return {"written": r.written, "skipped": r.skipped, "redone": r.redone, "ms": r.ms}
