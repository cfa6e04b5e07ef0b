#!/usr/bin/python3
"""Plots bench_skin's CSV: kernel time as a multiple of the bandwidth floor.

usage: python3 perf/plot.py out/perf/skin.csv docs/images/skin_perf.png
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(src, dst):
    rows = list(csv.DictReader(open(src)))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, backend in zip(axes, ("opencl", "reference")):
        for method, style in (("lbs", "-"), ("dqs", "--")):
            for k, color in (("4", "tab:blue"), ("8", "tab:orange")):
                pts = sorted((int(r["vertices"]), float(r["x_floor"])) for r in rows
                             if r["backend"] == backend and r["method"] == method and r["influences"] == k)
                if pts:
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], style, marker="o", color=color,
                            label=f"{method.upper()} K={k}")
        ax.axhline(1.0, color="gray", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("vertices")
        ax.set_title(f"{backend}: kernel time / floor (bytes / triad)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    axes[0].set_ylabel("x floor (1 = memory-bandwidth bound)")
    fig.tight_layout()
    fig.savefig(dst, dpi=110)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
