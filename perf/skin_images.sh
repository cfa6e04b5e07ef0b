#!/bin/sh
# The pictures of docs/algorithms.md's skinning sections, from the
# project's own output: the demo cylinder at the bend's peak (90-degree
# twist, 0.6 rad bend) and at the full 180-degree twist, under LBS, DQS,
# CoR, delta mush and direct delta mush. Needs BUILD (default
# build/release) and python3-matplotlib (perf/render_obj.py).
set -eu
B=${BUILD:-build/release}
PY=python3
[ -x /usr/bin/python3 ] && PY=/usr/bin/python3
t=$(mktemp -d /tmp/libdeform-images-XXXXXX)
trap 'rm -rf "$t"' EXIT
"$B/deform" demo --out "$t" --frames 24 --quiet > /dev/null
for f in 0011 0023; do
  set --
  for m in lbs dqs cor dm ddm; do
    label=$(echo "$m" | tr a-z A-Z)
    [ "$m" = cor ] && label=CoR
    set -- "$@" "$label=$t/demo_${m}_$f.obj"
  done
  name=skin_methods_bend
  [ "$f" = 0023 ] && name=skin_methods_twist
  $PY perf/render_obj.py "docs/images/$name.png" "$@"
done
