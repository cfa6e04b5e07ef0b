#!/bin/sh
# Heat-method geodesics against potpourri3d in one run (perf/bench_geodesic.py).
# potpourri3d comes from PyPI into the benchmark's virtual environment under
# build/ (the perf set-up only; the library never needs it).
set -eu
venv=build/perf-venv
sh perf/venv.sh potpourri3d
mkdir -p out/perf
DF_LIBRARY="$(pwd)/${BUILD:-build/release}/libdeform.so" "$venv/bin/python" perf/bench_geodesic.py --csv out/perf/geodesic.csv
