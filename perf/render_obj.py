#!/usr/bin/python3
"""Renders OBJ meshes side by side (flat-shaded, matplotlib) for the docs.

usage: python3 perf/render_obj.py OUT.png TITLE=FILE.obj [TITLE=FILE.obj ...]
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402


def read_obj(path):
    verts, faces = [], []
    for line in open(path):
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            verts.append(tuple(float(x) for x in parts[1:4]))
        elif parts[0] == "f":
            faces.append([int(p.split("/")[0]) - 1 for p in parts[1:]])
    return verts, faces


def shade(tri):
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = tri
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = cx - ax, cy - ay, cz - az
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    n = (nx * nx + ny * ny + nz * nz) ** 0.5 or 1.0
    light = (0.4, 0.5, 0.77)
    d = abs(nx * light[0] + ny * light[1] + nz * light[2]) / n
    g = 0.25 + 0.7 * d
    return (g * 0.55, g * 0.7, g * 0.95)


def main(out, items):
    fig = plt.figure(figsize=(4.2 * len(items), 5))
    for i, item in enumerate(items):
        title, path = item.split("=", 1)
        verts, faces = read_obj(path)
        # the meshes are y-up; matplotlib's vertical axis is z
        tris = [[(verts[j][0], verts[j][2], verts[j][1]) for j in f] for f in faces]
        ax = fig.add_subplot(1, len(items), i + 1, projection="3d")
        ax.add_collection3d(Poly3DCollection(tris, facecolors=[shade(t) for t in tris], edgecolors="none"))
        xs, zs, ys = zip(*[(x, z, y) for (x, y, z) in verts])
        c = [(max(a) + min(a)) / 2 for a in (xs, zs, ys)]
        r = max(max(a) - min(a) for a in (xs, zs, ys)) / 2
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - r, c[2] + r)
        ax.view_init(elev=12, azim=-60)
        ax.set_axis_off()
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=100)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
