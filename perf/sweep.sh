#!/bin/sh
# make sweep (issue 13): every kernel family over its sizes, with the floor
# and every installed peer measured in the same run, per-family CSVs in
# out/perf/, then out/perf/summary.csv, the plots and docs/perf.md's
# summary table (perf/summary.py). Peers that are not installed leave their
# row's peer empty and say so. Needs BUILD (default build/release).
#   sh perf/sweep.sh [--quick]   (--quick: the small sizes only, for a smoke run)
set -eu
B=${BUILD:-build/release}
P=$B/perf
o=out/perf
mkdir -p "$o"
quick=0
[ "${1:-}" = --quick ] && quick=1
t0=$(date +%s)
step() { echo "== $* ($(($(date +%s) - t0)) s)"; }
if [ "$quick" = 1 ]; then
  sizes=1000,10000,100000 rbf_q=100000 solve=20000 ffd=100000 cage=10000 idw=100000 methods=20000 body="1,8" peer_b=8
else
  sizes=1000,10000,100000,1000000,4000000 rbf_q=1000000 solve=100000 ffd=1000000 cage=100000 idw=1000000 methods=100000 body="1,64" peer_b=64
fi
venv=build/perf-venv
has() { [ -x "$venv/bin/python" ] && "$venv/bin/python" -c "import $1" 2> /dev/null; }
tmp=$(mktemp -d /tmp/libdeform-sweep-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
step skinning; "$P/bench_skin" --sizes "$sizes" --influences 4,8 --no-reference --csv "$o/skin.csv" > "$o/skin.txt"
step blendshapes; "$P/bench_blend" --csv "$o/blend.csv" > "$o/blend.txt"
step bodies; "$P/bench_body" --batches "$body" --csv "$o/body.csv" --frame-csv "$o/frame.csv" > "$o/body.txt"
if has smplx; then
  # one OpenBLAS thread: smplx's fastest set-up here (perf/peer_smplx.py)
  step "bodies (smplx)"
  OPENBLAS_NUM_THREADS=1 DF_LIBRARY="$(pwd)/$B/libdeform.so" "$venv/bin/python" perf/peer_smplx.py --batch $peer_b \
    --csv "$o/body_peer.csv" > "$o/body_peer.txt" 2>&1
else
  rm -f "$o/body_peer.csv"
  echo "bodies' peer skipped: sh perf/venv.sh smplx installs smplx into build/perf-venv (torch: python3-torch)"
fi
step rbf; "$P/bench_rbf" --queries "$rbf_q" --centers 1000 --csv "$o/rbf.csv" > "$o/rbf.txt"
peer=""
[ -x "$P/peer_viennacl" ] && peer="--peer $P/peer_viennacl"
step "sparse solves and ARAP${peer:+ (ViennaCL)}"
# shellcheck disable=SC2086
# no convergence-gap run (--gap-max 0: minutes); 20 single ARAP steps and a new handle set instead,
# with the spokes-and-rims energy (issue 13's row), the problem written for libigl
"$P/bench_solve" --sizes "$solve" $peer --gap-max 0 --step-runs 20 --energy spokes-and-rims --peer-dir "$tmp" \
  --csv "$o/solve.csv" > "$o/solve.txt"
if has igl; then
  step "ARAP (libigl)"
  n=$(sed -n '2s/,.*//p' "$o/solve.csv")
  "$venv/bin/python" perf/peer_arap.py "$tmp" "$n" --csv "$o/arap_peer.csv" > "$o/arap_peer.txt"
else
  rm -f "$o/arap_peer.csv"
  echo "ARAP's peer skipped: sh perf/venv.sh libigl installs libigl into build/perf-venv"
fi
step "skinning methods"; "$P/bench_methods" --vertices "$methods" --precompute-max 20000 --csv "$o/methods.csv" > "$o/methods.txt"
step ffd; "$P/bench_ffd" --points "$ffd" --csv "$o/ffd.csv" > "$o/ffd.txt"
step cage; "$P/bench_cage" --points "$cage" --csv "$o/cage.csv" > "$o/cage.txt"
step "weights (IDW)"; "$P/bench_weights" --points "$idw" --idw-only --csv "$o/weights.csv" > "$o/weights.txt"
if /usr/bin/python3 -c 'import dask, distributed' 2> /dev/null; then
  step bake
  if [ "$quick" = 1 ]; then /usr/bin/python3 perf/bench_bake.py --build "$B" --jobs 8 --frames 4 --csv "$o/bake.csv" > "$o/bake.txt"
  else /usr/bin/python3 perf/bench_bake.py --build "$B" --csv "$o/bake.csv" > "$o/bake.txt"; fi
fi
if has py_dem_bones; then
  step "fit-skin (Dem Bones)"
  DF_LIBRARY="$(pwd)/$B/libdeform.so" "$venv/bin/python" perf/bench_fitskin.py --csv "$o/fitskin.csv" > "$o/fitskin.txt"
else
  rm -f "$o/fitskin.csv"
  echo "fit-skin's peer skipped: sh perf/venv.sh py-dem-bones installs it into build/perf-venv"
fi
if has potpourri3d; then
  step "heat geodesics (potpourri3d)"
  g_rings=316
  [ "$quick" = 1 ] && g_rings=100
  DF_LIBRARY="$(pwd)/$B/libdeform.so" "$venv/bin/python" perf/bench_geodesic.py --rings $g_rings \
    --csv "$o/geodesic.csv" > "$o/geodesic.txt"
else
  step "heat geodesics"
  DF_LIBRARY="$(pwd)/$B/libdeform.so" /usr/bin/python3 perf/bench_geodesic.py --csv "$o/geodesic.csv" > "$o/geodesic.txt"
  echo "geodesics' peer skipped: sh perf/venv.sh potpourri3d installs it into build/perf-venv"
fi
step summary
/usr/bin/python3 perf/summary.py --dir "$o" --plots "$o"
echo "sweep: $(($(date +%s) - t0)) s"
