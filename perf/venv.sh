#!/bin/sh
# The benchmarks' peers from PyPI, in one virtual environment under build/
# (the perf set-up only; the library, its build and its tests never need
# it). The environment sees Debian's python3 packages (numpy, scipy, and
# torch from python3-torch, which `.ci/deps perf` installs), so smplx goes
# in without its dependencies rather than pulling PyPI's CUDA torch.
# A peer pip cannot install is named and skipped; its rows stay empty.
#   sh perf/venv.sh [libigl] [potpourri3d] [py-dem-bones] [smplx]   (none: all four)
set -eu
venv=build/perf-venv
[ -x "$venv/bin/python" ] || /usr/bin/python3 -m venv --system-site-packages "$venv"
[ $# -gt 0 ] || set -- libigl potpourri3d py-dem-bones smplx
status=0
for p in "$@"; do
  flags=""
  case $p in
    libigl) mod=igl ;;
    potpourri3d) mod=potpourri3d ;;
    py-dem-bones) mod=py_dem_bones ;;
    smplx) mod=smplx flags=--no-deps ;;
    *) echo "perf/venv.sh: unknown peer $p" >&2; exit 2 ;;
  esac
  "$venv/bin/python" -c "import $mod" 2> /dev/null && continue
  # shellcheck disable=SC2086
  if ! "$venv/bin/pip" install -q $flags "$p" || ! "$venv/bin/python" -c "import $mod" 2> /dev/null; then
    echo "perf/venv.sh: $p is not installed (pip or its import failed); the benchmarks leave its rows empty" >&2
    status=1
  fi
done
exit $status
