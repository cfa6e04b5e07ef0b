#!/bin/sh
# fit-skin against Dem Bones in one run (perf/bench_fitskin.py). py-dem-bones
# comes from PyPI into a virtual environment under build/ (the perf set-up
# only; the library never needs it).
set -eu
venv=build/perf-venv
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import py_dem_bones' 2> /dev/null; then
  /usr/bin/python3 -m venv --system-site-packages "$venv"
  "$venv/bin/pip" install -q py-dem-bones
fi
mkdir -p out/perf
DF_LIBRARY="$(pwd)/${BUILD:-build/release}/libdeform.so" "$venv/bin/python" perf/bench_fitskin.py --csv out/perf/fitskin.csv "$@"
