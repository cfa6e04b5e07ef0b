#!/bin/sh
# The pictures of docs/algorithms.md's space deformation sections, from the
# project's own output: the demo tube bent by a Bernstein lattice, and the
# same tube in a box cage whose top is pushed over, by mean value, Green and
# harmonic coordinates. Needs BUILD (default build/release) and
# python3-matplotlib (perf/render_obj.py).
set -eu
B=${BUILD:-build/release}
# Debian's python3 has python3-matplotlib (a pyenv python3 on PATH may not)
PY=python3
[ -x /usr/bin/python3 ] && PY=/usr/bin/python3
t=$(mktemp -d /tmp/libdeform-images-XXXXXX)
trap 'rm -rf "$t"' EXIT
"$B/deform" demo --out "$t" --frames 2 --quiet > /dev/null
tube="$t/demo_lbs_0000.obj"
# a lattice bend: the rest lattice, control points shifted in x by the
# square of their height (j along t = y)
"$B/deform" ffd "$tube" --make-lattice 2,3,2 --out "$t/rest.lat" --quiet
awk 'BEGIN { q = 0 } /^[-0-9]/ { j = int(q / 3) % 4; split($0, p, " "); printf "%.9g %s %s\n", p[1] + 0.35 * (j / 3) ^ 2, p[2], p[3]; ++q; next } { print }' "$t/rest.lat" > "$t/bent.lat"
"$B/deform" ffd "$tube" --lattice "$t/bent.lat" --out "$t/bent.obj" --quiet
$PY perf/render_obj.py docs/images/ffd_bend.png "rest=$tube" "lattice bend=$t/bent.obj"
# a box cage, its top face stretched 2.5x along x, pushed 0.3 and lifted 0.2:
# mean value and harmonic coordinates follow the affine stretch, Green
# coordinates keep the cross-sections rounder
printf 'v -0.4 -0.1 -0.4\nv 0.4 -0.1 -0.4\nv 0.4 2.1 -0.4\nv -0.4 2.1 -0.4\nv -0.4 -0.1 0.4\nv 0.4 -0.1 0.4\nv 0.4 2.1 0.4\nv -0.4 2.1 0.4\nf 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 3 4 8 7\nf 2 3 7 6\nf 4 1 5 8\n' > "$t/box.obj"
awk '$1 == "v" && $3 > 2 { printf "v %.9g %.9g %s\n", 2.5 * $2 + 0.3, $3 + 0.2, $4; next } { print }' "$t/box.obj" > "$t/box2.obj"
for c in mvc green harmonic; do
  "$B/deform" cage "$tube" --cage "$t/box.obj" --deformed "$t/box2.obj" --coords $c --out "$t/$c.obj" --quiet
done
$PY perf/render_obj.py docs/images/cage_coords.png "rest=$tube" "mean value=$t/mvc.obj" "Green=$t/green.obj" "harmonic=$t/harmonic.obj"
echo "wrote docs/images/ffd_bend.png and docs/images/cage_coords.png"
