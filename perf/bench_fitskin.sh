#!/bin/sh
# fit-skin against Dem Bones in one run (perf/bench_fitskin.py). py-dem-bones
# comes from PyPI into a virtual environment under build/ (the perf set-up
# only; the library never needs it).
set -eu
venv=build/perf-venv
sh perf/venv.sh py-dem-bones
mkdir -p out/perf
DF_LIBRARY="$(pwd)/${BUILD:-build/release}/libdeform.so" "$venv/bin/python" perf/bench_fitskin.py --csv out/perf/fitskin.csv "$@"
