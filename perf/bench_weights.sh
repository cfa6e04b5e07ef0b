#!/bin/sh
# Weights against libigl, in one run: bench_weights (IDW against the floor,
# biharmonic and bounded biharmonic weights on a wobbly ~50k-vertex tube
# with 20 point handles), then libigl's harmonic(k = 2) and bbw on the same
# tube and handles (perf/peer_bbw.py), then the ratios. libigl comes from
# PyPI into a virtual environment under build/ (the perf set-up only; the
# library never needs it). Needs BUILD (default build/release).
#   sh perf/bench_weights.sh [--rings R]
set -eu
B=${BUILD:-build/release}
rings=250
[ "${1:-}" = --rings ] && rings=$2
venv=build/perf-venv
sh perf/venv.sh libigl
t=$(mktemp -d /tmp/libdeform-weights-XXXXXX)
trap 'rm -rf "$t"' EXIT
mkdir -p out/perf
"$B/perf/bench_weights" --rings "$rings" --peer-dir "$t" --csv out/perf/weights.csv | tee "$t/ours.txt"
"$venv/bin/python" perf/peer_bbw.py "$t" | tee "$t/peer.txt"
ms() { sed -n "s/^$1, .*: \([0-9.]*\) ms.*/\1/p" "$2"; }
energy() { sed -n "s/^$1, .*energy \([0-9.e+-]*\).*/\1/p" "$2"; }
awk -v a="$(ms bbw "$t/ours.txt")" -v b="$(ms 'libigl bbw' "$t/peer.txt")" \
    -v ea="$(energy bbw "$t/ours.txt")" -v eb="$(energy 'libigl bbw' "$t/peer.txt")" \
    -v ha="$(ms biharmonic "$t/ours.txt")" -v hb="$(ms 'libigl biharmonic' "$t/peer.txt")" \
    'BEGIN { printf "bbw: libigl / ours = %.2fx faster; energy ours / libigl (normalised) = %.4f\n", b / a, ea / eb;
             printf "biharmonic: libigl / ours = %.2fx\n", hb / ha }'
