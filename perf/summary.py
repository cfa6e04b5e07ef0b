"""out/perf/summary.csv from the sweep's per-family CSVs (issue 13):
    workload,ours_ms,peer,peer_ms,ratio,floor_ms,x_floor
one row per target, ratio = ours_ms / peer_ms and x_floor = ours_ms /
floor_ms (empty where there is no peer or floor; a missing peer is named
"NAME (not installed)" or "NAME (not measured)"). With --markdown FILE it
also rewrites the table between the <!-- summary --> markers of FILE (the
machine and the date from the CSVs' run), and with --plots DIR draws the
skinning sweep (time and fraction of the floor against size).
    python3 perf/summary.py [--dir out/perf] [--markdown docs/perf.md] [--plots docs/images]"""
import argparse
import csv
import datetime
import os
import platform


def rows_of(path):
    if not os.path.isfile(path):
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def pick(rows, **match):
    for r in rows:
        if all(str(r.get(k)) == str(v) for k, v in match.items()):
            return r
    return None


def num(r, key):
    try:
        v = float(r[key]) if r and r.get(key) not in (None, "", "nan") else None
        return v if v is None or v == v else None
    except ValueError:
        return None


def summary(d):
    out = []

    def add(name, ours, peer="", peer_ms=None, floor=None):
        out.append({"workload": name, "ours_ms": ours, "peer": peer, "peer_ms": peer_ms,
                    "ratio": ours / peer_ms if ours and peer_ms else None,
                    "floor_ms": floor, "x_floor": ours / floor if ours and floor else None})

    skin = rows_of(os.path.join(d, "skin.csv"))
    for method in ("lbs", "dqs"):
        r = pick(skin, method=method, backend="opencl", vertices=1000000, influences=4)
        add("%s_1m_k4_kernel" % method, num(r, "kernel_ms"), floor=num(r, "floor_ms"))
        if method == "lbs":
            add("lbs_1m_k4_wall", num(r, "wall_ms"), floor=num(r, "floor_ms"))
    r = pick(rows_of(os.path.join(d, "blend.csv")), vertices=100000, targets=52)
    add("blend_100k_52", num(r, "kernel_ms"), floor=num(r, "floor_ms"))
    r = pick(rows_of(os.path.join(d, "frame.csv")), vertices=100000, targets=52)
    add("frame_100k_52", num(r, "fused_ms"), floor=num(r, "fused_floor_ms"))
    rbf = rows_of(os.path.join(d, "rbf.csv"))
    for kernel, name in (("gaussian", "rbf_gauss_1m_1k"), ("thin-plate", "rbf_tps_1m_1k")):
        r = pick(rbf, kernel=kernel, queries=1000000, centers=1000)
        add(name, num(r, "kernel_ms"), "OpenMP SIMD C loop" if num(r, "peer_ms") else "OpenMP SIMD C loop (not measured)",
            num(r, "peer_ms"))
    r = pick(rows_of(os.path.join(d, "solve.csv")), vertices=100000) or (rows_of(os.path.join(d, "solve.csv")) or [None])[0]
    vcl = num(r, "viennacl_iter_ms_1rhs")
    add("cg1_100k", num(r, "cg1_iter_ms"), "ViennaCL" if vcl and vcl > 0 else "ViennaCL (not installed)",
        vcl if vcl and vcl > 0 else None)
    # one steady ARAP iteration, everything it costs (bench_solve's arap_iter_wall_ms), against libigl's
    # arap_solve with max_iter 1 on the same problem (perf/peer_arap.py); a new handle set against
    # arap_precomputation
    ap = pick(rows_of(os.path.join(d, "arap_peer.csv")), vertices=r["vertices"]) if r else None
    igl = "libigl" if ap else "libigl (not installed)"
    add("arap_iter_100k", num(r, "arap_iter_wall_ms"), igl, num(ap, "igl_iter_ms"))
    add("arap_setup_100k", num(r, "arap_setup_ms"), igl, num(ap, "igl_setup_ms"))
    r = pick(rows_of(os.path.join(d, "body.csv")), batch=64)
    peer_rows = rows_of(os.path.join(d, "body_peer.csv"))
    bp = pick(peer_rows, batch=64)
    add("body_b64", num(r, "wall_ms"),
        "smplx" if bp else "smplx (not measured at batch 64)" if peer_rows else "smplx (not installed)",
        num(bp, "smplx_ms"))
    # the families that landed after the issue: each its own row
    ffd = rows_of(os.path.join(d, "ffd.csv"))
    for case, name in (("bernstein-3x3x3", "ffd_bernstein3"), ("bspline-8x8x8", "ffd_bspline8")):
        r = pick(ffd, case=case, normals=0)
        add(name + ("_%s" % r["points"] if r else ""), num(r, "kernel_ms"), floor=num(r, "floor_ms"))
    r = (rows_of(os.path.join(d, "cage.csv")) or [None])[0]
    add("cage_mvc_run", num(r, "run_ms"), floor=num(r, "floor_ms"))
    r = (rows_of(os.path.join(d, "cage.csv")) or [None])[0]
    add("cage_mvc_weights", num(r, "weights_ms"), "OpenMP SIMD C loop", num(r, "peer_ms"))
    r = pick(rows_of(os.path.join(d, "weights.csv")), case="idw")
    add("weights_idw", num(r, "ms"), floor=num(r, "floor_ms"))
    methods = rows_of(os.path.join(d, "methods.csv"))
    for m in ("cor", "dm", "ddm"):
        frames = [x for x in methods if x.get("what") == m]
        r = frames[-1] if frames else None
        add("%s_frame_%s" % (m, r["vertices"] if r else "100k"), num(r, "ms"), floor=num(r, "floor_ms"))
    bake = rows_of(os.path.join(d, "bake.csv"))
    serial = pick(bake, what="serial deform bake")
    two = pick(bake, what="dask strong", workers=2)
    if serial and two:
        add("bake_64_bodies_dask2", 1000.0 * float(two["seconds"]), "serial deform bake", 1000.0 * float(serial["seconds"]))
    fs = rows_of(os.path.join(d, "fitskin.csv"))
    for r in fs:
        add("fitskin_3k_20_%s" % r["data"], 1000 * float(r["ours_s"]), "Dem Bones", 1000 * float(r["peer_s"]))
    if not fs:
        add("fitskin_3k_20_lbs", None, "Dem Bones (not installed)")
    for r in rows_of(os.path.join(d, "geodesic.csv")):
        peer_ms = num(r, "peer_ms")
        add("geodesic_%s_%s" % (r["vertices"], r["what"]), num(r, "ours_ms"),
            "potpourri3d" if peer_ms is not None else "potpourri3d (not installed)", peer_ms)
    return out


def fmt(v):
    return "" if v is None else ("%.4g" % v)


def write_csv(rows, path):
    with open(path, "w") as f:
        f.write("workload,ours_ms,peer,peer_ms,ratio,floor_ms,x_floor\n")
        for r in rows:
            f.write(",".join([r["workload"], fmt(r["ours_ms"]), r["peer"], fmt(r["peer_ms"]), fmt(r["ratio"]),
                              fmt(r["floor_ms"]), fmt(r["x_floor"])]) + "\n")


def markdown(rows, path, d):
    with open(path) as f:
        text = f.read()
    begin, end = "<!-- summary -->", "<!-- /summary -->"
    stamp = datetime.datetime.fromtimestamp(os.path.getmtime(os.path.join(d, "summary.csv"))).strftime("%Y-%m-%d")
    table = ["%s (regenerated by `perf/summary.py` from `make sweep`'s CSVs; %s, %s, %d cores)" % (
        begin, stamp, platform.processor() or platform.machine(), os.cpu_count() or 0), "",
        "| workload | ours ms | peer | peer ms | ours / peer | floor ms | x floor |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        table.append("| %s | %s | %s | %s | %s | %s | %s |" % (r["workload"], fmt(r["ours_ms"]), r["peer"], fmt(r["peer_ms"]),
                                                         fmt(r["ratio"]), fmt(r["floor_ms"]), fmt(r["x_floor"])))
    table.append("")
    table.append(end)
    block = "\n".join(table)
    if begin in text and end in text:
        i, j = text.index(begin), text.index(end) + len(end)
        text = text[:i] + block + text[j:]
    else:
        text = text.rstrip("\n") + "\n\n## Sweep summary (issue 13)\n\n" + block + "\n"
    with open(path, "w") as f:
        f.write(text)


def plots(d, outdir):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plots skipped: apt-get install python3-matplotlib")
        return
    skin = [r for r in rows_of(os.path.join(d, "skin.csv")) if r["backend"] == "opencl"]
    if not skin:
        return
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for method in ("lbs", "dqs"):
        for k in sorted({r["influences"] for r in skin}):
            rs = sorted((r for r in skin if r["method"] == method and r["influences"] == k), key=lambda r: int(r["vertices"]))
            if not rs:
                continue
            n = [int(r["vertices"]) for r in rs]
            a.loglog(n, [float(r["kernel_ms"]) for r in rs], "o-", label="%s K=%s" % (method, k))
            b.semilogx(n, [1 / float(r["x_floor"]) for r in rs], "o-", label="%s K=%s" % (method, k))
    for k, style in (("4", "k--"), ("8", "k:")):
        rs = sorted((r for r in skin if r["method"] == "lbs" and r["influences"] == k), key=lambda r: int(r["vertices"]))
        if rs:
            a.loglog([int(r["vertices"]) for r in rs], [float(r["floor_ms"]) for r in rs], style, label="floor K=%s" % k)
    a.set_xlabel("vertices"), a.set_ylabel("kernel ms"), a.legend(fontsize=7), a.set_title("skinning kernel time")
    b.set_xlabel("vertices"), b.set_ylabel("fraction of the floor"), b.set_ylim(0, 1.1), b.legend(fontsize=7)
    b.set_title("floor time / kernel time")
    fig.tight_layout()
    os.makedirs(outdir, exist_ok=True)
    fig.savefig(os.path.join(outdir, "sweep_skin.png"), dpi=90)
    print("plot: %s" % os.path.join(outdir, "sweep_skin.png"))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", default=os.path.join("out", "perf"))
    ap.add_argument("--markdown")
    ap.add_argument("--plots")
    a = ap.parse_args()
    rows = summary(a.dir)
    path = os.path.join(a.dir, "summary.csv")
    write_csv(rows, path)
    print(open(path).read(), end="")
    if a.markdown:
        markdown(rows, a.markdown, a.dir)
    if a.plots:
        plots(a.dir, a.plots)


if __name__ == "__main__":
    main()
