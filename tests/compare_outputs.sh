#!/bin/sh
# Byte-identity of the CLI across a restructuring: builds the commit REF
# (default: the last commit before the wings of issue 11) in a worktree
# under build/compare/, runs a fixed set of `deform` commands with it and
# with build/release/deform, and compares every file they write and every
# stdout that carries no timing, byte for byte. Two expected differences
# are allowed and nothing else: a glTF's asset.generator names the library
# version (1.0.0 since the API change), so .gltf / .glb files are compared
# with that one field blanked (JSON and binary chunks otherwise exact);
# and --help text is generated from the option tables since then, so it
# is not compared here (tests/cli.sh checks it).
#   sh tests/compare_outputs.sh [REF]      (needs `make all`; git history)
# Prints "N passed, N failed" and exits 1 on any difference.
set -u
cd "$(dirname "$0")/.."
REF=${1:-c59dd81}
NEW=$(pwd)/build/release/deform
root=$(pwd)/build/compare
[ -x "$NEW" ] || { echo "build/release/deform missing: run make all" >&2; exit 2; }
rm -rf "$root"
mkdir -p "$root"
git worktree prune
git worktree add -q --detach "$root/src" "$REF" || exit 2
trap 'git worktree remove --force "$root/src" 2>/dev/null' EXIT
( cd "$root/src" && make -s -j2 config=release build/release/deform > "$root/build.log" 2>&1 ) ||
  { tail -n 20 "$root/build.log"; exit 2; }
OLD=$root/src/build/release/deform
assets=$(cd .. && pwd)/shared/assets

# run D OUTDIR: the command set, all outputs under OUTDIR
run() {
  D=$1
  mkdir -p "$2"
  cd "$2" || return
  o=.  # relative paths: messages that name a file must not name the folder
  # stdout files ending in .stdout are compared; .log ones hold timings
  "$D" demo --out "$o/demo" --frames 3 > "$o/demo.log"
  "$D" demo --out "$o/demoref" --frames 2 --backend reference > "$o/demoref.log"
  rig="$o/demo/demo_rig.glb"
  "$D" info "$rig" > "$o/info-rig.stdout"
  "$D" info "$o/demo/demo_lbs_0000.obj" > "$o/info-obj.stdout"
  "$D" skin "$rig" --time 0.5 --out "$o/one.obj" -q
  "$D" skin "$rig" --frames 2:5 --fps 10 --method dqs --out "$o/f_%04d.ply" -q
  "$D" skin "$rig" --frames 0:4 --out "$o/all.glb" -q
  "$D" skin "$rig" --anim bend --time 1 --out "$o/static.gltf" -q
  "$D" skin "$rig" --time 0.5 --out "$o/r.stl" -q
  "$D" skin "$rig" --time 0.5 --out "$o/r.off" --backend reference -q
  for a in "$assets"/*.gltf "$assets"/*.glb; do
    [ -f "$a" ] || continue
    n=$(basename "$a" | tr . _)
    "$D" info "$a" > "$o/info-$n.stdout" 2>&1
    "$D" skin "$a" --time 0.5 --out "$o/$n.obj" -q 2> /dev/null
    "$D" skin "$a" --frames 0:3 --out "$o/$n.glb" -q 2> /dev/null
  done
  cyl="$o/demo/demo_lbs_0000.obj"
  printf 'fixed 0-47\nrotate 3072-3119 0 0 1 60 0 2 0\n' > "$o/h.txt"
  "$D" arap "$cyl" --handles "$o/h.txt" --iters 3 --out "$o/arap.obj" -q
  "$D" arap "$cyl" --handles "$o/h.txt" --iters 2 --energy rims --out "$o/arap2.ply" -q --backend reference
  "$D" laplacian "$cyl" --handles "$o/h.txt" --out "$o/lap.obj" -q
  "$D" laplacian "$cyl" --handles "$o/h.txt" --rotation-invariant --cotan --soft 5 --out "$o/lap2.ply" -q
  printf 'v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n' > "$o/sqa.obj"
  printf 'v 0 0 0\nv 0 1 0\nv -1 1 0\nv -1 0 0\nf 1 2 3\nf 1 3 4\n' > "$o/sqb.obj"
  printf 'tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 3\n' > "$o/ta.tet"
  printf 'tet 1\nvertices 4\n0 0 0\n0 1 0\n-1 0 0\n0 0 1\ntets 1\n0 1 2 3\n' > "$o/tb.tet"
  "$D" interpolate "$o/sqa.obj" "$o/sqb.obj" --t 0.5 --out "$o/sqh.obj" -q
  "$D" interpolate "$o/ta.tet" "$o/tb.tet" --t 0.5 --out "$o/th.tet" -q
  printf '0 0 1\n1 0 2\n0 1 3\n1 1 4\n0.5 0.5 2.5\n' > "$o/pts.txt"
  printf '0.25 0.75\n0.5 0.1\n' > "$o/qs.txt"
  "$D" rbf --points "$o/pts.txt" --dim 2 --queries "$o/qs.txt" --out "$o/rbf.txt" --kernel thin-plate -q
  "$D" rbf --points "$o/pts.txt" --dim 2 --queries "$o/qs.txt" --out "$o/rbf2.txt" -q
  "$D" smpl --synthetic --write-model "$o/body.dfbody" -q
  "$D" smpl --model "$o/body.dfbody" --betas 0 --joint 18=0,0,1.5707963 --out "$o/body.obj" --joints-out "$o/joints.txt" -q
  "$D" face-fit --write-synthetic "$o/face.glb" --resolution 16 --identities 3
  "$D" morph "$o/face.glb" --set jawOpen=1 --out "$o/jaw.obj" -q
  "$D" face-fit --rig "$o/face.glb" --target "$o/jaw.obj" --out "$o/w.txt" --mesh-out "$o/fit.obj" -q
  printf "drivers bone1\nexample - bone1=0,0,0,1\nexample bulge bone1=0,0,0.5,0.8660254\n" > "$o/ex.txt"
  "$D" psd "$rig" --examples "$o/ex.txt" --joint bone1=0,0,0.5,0.8660254 --out "$o/psd1.obj" --weights-out "$o/psdw.txt" -q
  "$D" psd "$rig" --examples "$o/ex.txt" --anim bend --time 0.5 --per-vertex --out "$o/psd2.obj" -q
}

(run "$OLD" "$root/old") 2> "$root/old.stderr"
(run "$NEW" "$root/new") 2> "$root/new.stderr"
# same_gltf A B: equal once asset.generator is blanked (exit 0)
same_gltf() {
  python3 - "$1" "$2" << 'PY'
import json, struct, sys
def norm(path):
    b = open(path, 'rb').read()
    if b[:4] == b'glTF':
        n = struct.unpack_from('<I', b, 12)[0]
        doc, rest = json.loads(b[20:20 + n]), b[20 + n:]
    else:
        doc, rest = json.loads(b), b''
    doc.get('asset', {}).pop('generator', None)
    return json.dumps(doc, sort_keys=True), rest.lstrip(b' ')
sys.exit(0 if norm(sys.argv[1]) == norm(sys.argv[2]) else 1)
PY
}
pass=0 fail=0
for f in $(cd "$root/old" && find . -type f ! -name '*.log' | sort); do
  if cmp -s "$root/old/$f" "$root/new/$f"; then pass=$((pass + 1))
  elif case "$f" in *.gltf|*.glb) same_gltf "$root/old/$f" "$root/new/$f" ;; *) false ;; esac; then
    pass=$((pass + 1)); echo "same but the generator: $f"
  else fail=$((fail + 1)); echo "DIFFERS: $f"; fi
done
for f in $(cd "$root/new" && find . -type f ! -name '*.log' | sort); do
  [ -e "$root/old/$f" ] || { fail=$((fail + 1)); echo "ONLY NEW: $f"; }
done
echo "compare_outputs vs $REF: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
