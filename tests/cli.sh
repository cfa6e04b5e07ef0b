#!/bin/sh
# CLI tests for `deform`: exit codes, messages, files written (and not
# written on failure). Needs BUILD. Closing line: "cli: N passed, N failed".
set -u
D="$BUILD/deform"
# Under ASan, LeakSanitizer's exit-time check can deadlock against PoCL's
# worker threads (seen: the main thread stopping the world while a PoCL
# thread symbolises a stack); leaks are checked by the unit tests instead.
export ASAN_OPTIONS="${ASAN_OPTIONS:-}${ASAN_OPTIONS:+:}detect_leaks=0"
tmp=$(mktemp -d /tmp/libdeform-cli-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
pass=0
fail=0

# expect NAME STATUS PATTERN -- command...: runs the command, checks its exit
# status and that stdout+stderr match the extended regex PATTERN.
expect() {
  name=$1 want=$2 pattern=$3
  shift 4
  timeout 300 "$@" > "$tmp/out" 2>&1
  got=$?
  [ "$got" -eq 124 ] && echo "    (timed out after 300 s)" >> "$tmp/out"
  if [ "$got" -ne "$want" ]; then
    echo "FAIL $name: exit $got, want $want"
    sed 's/^/    /' "$tmp/out" | head -n 20
    fail=$((fail + 1))
  elif [ -n "$pattern" ] && ! grep -Eq -e "$pattern" "$tmp/out"; then
    echo "FAIL $name: output does not match /$pattern/"
    sed 's/^/    /' "$tmp/out" | head -n 20
    fail=$((fail + 1))
  else
    echo "ok   $name"
    pass=$((pass + 1))
  fi
}

# check NAME -- test-expression...
check() {
  name=$1
  shift 2
  if "$@"; then
    echo "ok   $name"
    pass=$((pass + 1))
  else
    echo "FAIL $name"
    fail=$((fail + 1))
  fi
}

noicd="$tmp/no-icd"
mkdir -p "$noicd"

expect help 0 "^usage: deform COMMAND" -- "$D" --help
expect no-args 2 "^usage:" -- "$D"
expect unknown-command 2 "unknown command 'frobnicate'" -- "$D" frobnicate
expect version 0 "^libdeform [0-9]+\.[0-9]+\.[0-9]+" -- "$D" version
expect demo-help 0 "usage: deform demo" -- "$D" demo --help
expect devices-help 0 "usage: deform devices" -- "$D" devices --help
expect demo-bad-frames 2 "--frames 'x'" -- "$D" demo --frames x
expect demo-unknown-option 2 "unknown option '--bogus'" -- "$D" demo --bogus
expect demo-bad-backend 2 "--backend 'gpu'" -- "$D" demo --backend gpu

expect demo-writes-frames 0 "max error vs reference" -- "$D" demo --out "$tmp/demo" --frames 3
check demo-lbs-files -- test -s "$tmp/demo/demo_lbs_0000.obj" -a -s "$tmp/demo/demo_lbs_0002.obj"
check demo-dqs-files -- test -s "$tmp/demo/demo_dqs_0002.obj" -a ! -e "$tmp/demo/demo_dqs_0003.obj"
check demo-cor-files -- test -s "$tmp/demo/demo_cor_0002.obj" -a ! -e "$tmp/demo/demo_cor_0003.obj"
check demo-dm-files -- test -s "$tmp/demo/demo_dm_0002.obj" -a ! -e "$tmp/demo/demo_dm_0003.obj"
check demo-ddm-files -- test -s "$tmp/demo/demo_ddm_0002.obj" -a ! -e "$tmp/demo/demo_ddm_0003.obj"
check demo-no-temp-files -- test -z "$(ls "$tmp/demo" | grep '\.tmp$')"
check demo-obj-content -- test "$(grep -c '^v ' "$tmp/demo/demo_lbs_0001.obj")" -eq 3120 -a "$(grep -c '^f ' "$tmp/demo/demo_lbs_0001.obj")" -eq 6144
expect demo-report 0 "DQS mean 0\.2500 \(100\.0% of rest\)" -- "$D" demo --no-write --frames 2
expect demo-report-cor 0 "CoR mean 0\.2500 \(100\.0% of rest\)" -- "$D" demo --no-write --frames 2
expect demo-report-volume 0 "volume change at the bend's peak \(frame [0-9]+\): LBS -[0-9.]+%, DQS [-+][0-9.]+%, CoR [-+][0-9.]+%, DM [-+][0-9.]+%, DDM [-+][0-9.]+%" -- "$D" demo --no-write --frames 5
expect demo-report-dm 0 "DM +[0-9.]+ ms/frame .*max error vs reference" -- "$D" demo --no-write --frames 3
expect demo-unwritable-dir 1 "cannot create" -- "$D" demo --out /proc/libdeform-no-such-dir --frames 2
expect demo-reference 0 "device +reference \(CPU, double\)" -- env DF_BACKEND=reference "$D" demo --no-write --frames 2
expect demo-bad-env-backend 2 "DF_BACKEND='bogus'" -- env DF_BACKEND=bogus "$D" demo --no-write --frames 2

expect devices-lists 0 "^\* [0-9]+:[0-9]+ " -- "$D" devices
expect devices-no-match 3 "no device 9 on platform 9" -- "$D" devices --device 9:9
expect demo-device-no-match 3 "DF_ERR_NO_DEVICE: .*matches no platform or device name" -- "$D" demo --no-write --device no-such-device-xyz
expect devices-none 0 "no OpenCL platform or device found" -- env OCL_ICD_VENDORS="$noicd" "$D" devices
expect auto-falls-back 0 "using the reference backend" -- env OCL_ICD_VENDORS="$noicd" "$D" demo --no-write --frames 2
expect auto-quiet-no-notice 0 "" -- env OCL_ICD_VENDORS="$noicd" "$D" demo --no-write --frames 2 --quiet
check auto-quiet-silent-stderr -- test -z "$(OCL_ICD_VENDORS="$noicd" "$D" demo --no-write --frames 2 --quiet 2>&1 >/dev/null)"
expect opencl-without-device 3 "DF_ERR_NO_DEVICE" -- env OCL_ICD_VENDORS="$noicd" "$D" demo --no-write --backend opencl

expect demo-bad-local-size 1 "DF_LOCAL_SIZE='abc'" -- env DF_LOCAL_SIZE=abc "$D" demo --no-write --frames 2 --backend opencl
expect demo-local-size 0 "max error vs reference" -- env DF_LOCAL_SIZE=64 "$D" demo --no-write --frames 2 --backend opencl

# deform info on mesh files
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 7 7 7\nf 1 2 3\nf 2 1 4\nf 1 2 5\n' > "$tmp/fin.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n' > "$tmp/oob.obj"
expect info-help 0 "usage: deform info" -- "$D" info --help
expect info-no-file 2 "usage: deform info" -- "$D" info
expect info-demo-mesh 0 "edges +9264 \(96 on a boundary\)" -- "$D" info "$tmp/demo/demo_lbs_0000.obj"
expect info-defects 0 "non-manifold edges +1 \(first: edge 0-1\)" -- "$D" info "$tmp/fin.obj"
expect info-isolated 0 "isolated vertices +1 \(first: vertex 5\)" -- "$D" info "$tmp/fin.obj"
expect info-bad-index 1 "oob.obj:5: face corner 2 refers to vertex 9" -- "$D" info "$tmp/oob.obj"
expect info-missing 1 "cannot open" -- "$D" info "$tmp/missing.ply"
expect info-unknown-ext 1 "unknown mesh extension" -- "$D" info "$tmp/demo"

# glTF: the demo's rig (skinned, morphing, animated), info, skin, bad files
rig="$tmp/demo/demo_rig.glb"
check demo-rig-written -- test -s "$rig"
expect info-gltf 0 "skin 0 \(2 joints, 4 influences per vertex\), 1 morph targets" -- "$D" info "$rig"
expect info-gltf-targets 0 "targets: bulge" -- "$D" info "$rig"
expect info-gltf-anim 0 "0 'bend': 0\.000 \.\. 2\.000 s" -- "$D" info "$rig"
expect skin-help 0 "usage: deform skin" -- "$D" skin --help
expect skin-no-file 2 "usage: deform skin" -- "$D" skin
expect skin-summary 0 "animation +0 'bend'" -- "$D" skin "$rig" --time 0.5
expect skin-one-obj 0 "wrote +$tmp/one.obj" -- "$D" skin "$rig" --time 0.5 --out "$tmp/one.obj"
check skin-obj-content -- test "$(grep -c '^v ' "$tmp/one.obj")" -eq 3120 -a "$(grep -c '^f ' "$tmp/one.obj")" -eq 6144
expect skin-pattern 0 "frames +2\.\.5 at 10 fps" -- "$D" skin "$rig" --frames 2:5 --fps 10 --method dqs --out "$tmp/f_%04d.ply"
check skin-pattern-files -- test -s "$tmp/f_0002.ply" -a -s "$tmp/f_0005.ply" -a ! -e "$tmp/f_0006.ply" -a ! -e "$tmp/f_0001.ply"
expect skin-one-gltf 0 "one file, frames as an animation" -- "$D" skin "$rig" --frames 0:4 --out "$tmp/all.glb"
expect skin-one-gltf-info 0 "draws +5 " -- "$D" info "$tmp/all.glb"
expect skin-static-gltf 0 "wrote" -- "$D" skin "$rig" --anim bend --time 1 --out "$tmp/static.gltf"
expect skin-static-gltf-info 0 "draws +1 \(3120 vertices, 6144 triangles\)" -- "$D" info "$tmp/static.gltf"
expect skin-check 0 "LBS" -- "$D" skin "$rig" --time 0.7 --check --backend opencl
expect skin-cor-check 0 "method +CoR" -- "$D" skin "$rig" --time 0.7 --method cor --check --backend opencl
expect skin-cor-reference 0 "method +CoR" -- env DF_BACKEND=reference "$D" skin "$rig" --time 0.7 --method cor --out "$tmp/cor_ref.obj"
expect skin-cor-opencl 0 "wrote" -- "$D" skin "$rig" --time 0.7 --method cor --backend opencl --out "$tmp/cor_cl.obj"
check skin-cor-same -- test "$(paste -d' ' "$tmp/cor_ref.obj" "$tmp/cor_cl.obj" | awk '$1 == "v" { n++; for (k = 2; k <= 4; ++k) { d = $k - $(k + 4); if (d < 0) d = -d; if (d > m) m = d } } END { print (n == 3120 && m < 1e-4) ? "ok" : n " vertices, max " m }')" = ok
expect skin-cor-cache-write 0 "centers +computed, written to $tmp/c.cor" -- "$D" skin "$rig" --time 0.7 --method cor --cor-cache "$tmp/c.cor" --out "$tmp/cc1.obj"
expect skin-cor-cache-read 0 "centers +read from $tmp/c.cor" -- "$D" skin "$rig" --time 0.7 --method cor --cor-cache "$tmp/c.cor" --out "$tmp/cc2.obj"
check skin-cor-cache-same -- cmp -s "$tmp/cc1.obj" "$tmp/cc2.obj"
check skin-cor-cache-matches -- cmp -s "$tmp/cc1.obj" "$tmp/cor_cl.obj"
head -c 100 /dev/urandom > "$tmp/junk.cor"
expect skin-cor-cache-junk 0 "has the wrong size for this file" -- "$D" skin "$rig" --time 0.7 --method cor --cor-cache "$tmp/junk.cor"
check skin-cor-cache-junk-rewritten -- cmp -s "$tmp/junk.cor" "$tmp/c.cor"
cp "$tmp/c.cor" "$tmp/key.cor" && printf 'X' | dd of="$tmp/key.cor" bs=1 seek=9 conv=notrunc 2> /dev/null
expect skin-cor-cache-key 0 "was made for another asset or version" -- "$D" skin "$rig" --time 0.7 --method cor --cor-cache "$tmp/key.cor"
cp "$tmp/c.cor" "$tmp/nan.cor" && printf '\000\000\300\177' | dd of="$tmp/nan.cor" bs=1 seek=40 conv=notrunc 2> /dev/null
expect skin-cor-cache-nan 0 "holds a value that is not finite" -- "$D" skin "$rig" --time 0.7 --method cor --cor-cache "$tmp/nan.cor"
expect skin-cor-cache-lbs 0 "--cor-cache is only read with --method cor" -- "$D" skin "$rig" --time 0.7 --cor-cache "$tmp/c.cor"
expect skin-cor-cache-unwritable 1 "--cor-cache" -- "$D" skin "$rig" --time 0.7 --method cor --cor-cache /proc/libdeform-no-such-dir/c.cor
expect skin-lbs-07 0 "wrote" -- "$D" skin "$rig" --time 0.7 --backend opencl --out "$tmp/lbs07.obj"
expect skin-dm-check 0 "method +delta mush" -- "$D" skin "$rig" --time 0.7 --method dm --check --backend opencl
expect skin-dm-reference 0 "method +delta mush" -- env DF_BACKEND=reference "$D" skin "$rig" --time 0.7 --method dm --out "$tmp/dm_ref.obj"
expect skin-dm-opencl 0 "wrote" -- "$D" skin "$rig" --time 0.7 --method dm --backend opencl --out "$tmp/dm_cl.obj"
check skin-dm-same -- test "$(paste -d' ' "$tmp/dm_ref.obj" "$tmp/dm_cl.obj" | awk '$1 == "v" { n++; for (k = 2; k <= 4; ++k) { d = $k - $(k + 4); if (d < 0) d = -d; if (d > m) m = d } } END { print (n == 3120 && m < 1e-4) ? "ok" : n " vertices, max " m }')" = ok
check skin-dm-not-lbs -- test "$(paste -d' ' "$tmp/dm_cl.obj" "$tmp/lbs07.obj" | awk '$1 == "v" { for (k = 2; k <= 4; ++k) { d = $k - $(k + 4); if (d < 0) d = -d; if (d > m) m = d } } END { print (m > 1e-3) ? "ok" : "max " m }')" = ok
expect skin-ddm-check 0 "method +direct delta mush" -- "$D" skin "$rig" --time 0.7 --method ddm --check --backend opencl
expect skin-ddm-reference 0 "wrote" -- env DF_BACKEND=reference "$D" skin "$rig" --time 0.7 --method ddm --out "$tmp/ddm_ref.obj"
expect skin-ddm-opencl 0 "wrote" -- "$D" skin "$rig" --time 0.7 --method ddm --backend opencl --out "$tmp/ddm_cl.obj"
check skin-ddm-same -- test "$(paste -d' ' "$tmp/ddm_ref.obj" "$tmp/ddm_cl.obj" | awk '$1 == "v" { n++; for (k = 2; k <= 4; ++k) { d = $k - $(k + 4); if (d < 0) d = -d; if (d > m) m = d } } END { print (n == 3120 && m < 1e-4) ? "ok" : n " vertices, max " m }')" = ok
expect skin-dm-frames 0 "one file, frames as an animation" -- "$D" skin "$rig" --frames 0:3 --method dm --out "$tmp/dm_all.glb"
check skin-cor-not-lbs -- test "$(paste -d' ' "$tmp/cor_cl.obj" "$tmp/lbs07.obj" | awk '$1 == "v" { for (k = 2; k <= 4; ++k) { d = $k - $(k + 4); if (d < 0) d = -d; if (d > m) m = d } } END { print (m > 1e-3) ? "ok" : "max " m }')" = ok
expect skin-frames-to-obj 2 "use a %04d pattern" -- "$D" skin "$rig" --frames 0:3 --out "$tmp/x.obj"
expect skin-time-and-frames 2 "exclude each other" -- "$D" skin "$rig" --frames 0:3 --time 1
expect skin-bad-frames 2 "--frames '3:1'" -- "$D" skin "$rig" --frames 3:1
expect skin-bad-method 2 "--method 'fancy'" -- "$D" skin "$rig" --method fancy
expect skin-bad-anim 2 "no animation 'walk' \(the file has 1: 0 'bend'\)" -- "$D" skin "$rig" --anim walk
expect skin-no-device 3 "DF_ERR_NO_DEVICE" -- env OCL_ICD_VENDORS="$noicd" "$D" skin "$rig" --backend opencl
expect skin-not-gltf 1 "skin" -- "$D" skin "$tmp/one.obj"
expect skin-stl-normals 0 "wrote" -- "$D" skin "$rig" --time 0.5 --out "$tmp/r.stl"
check skin-stl-facets -- test "$(grep -c '^facet normal' "$tmp/r.stl")" -eq 6144
expect skin-out-folder 2 "is a folder; give the output a file name" -- "$D" skin "$rig" --time 0.5 --out "$tmp/"
# usage errors exit 2 (docs/cli.md): an output format nothing can write, an
# animation index past the file's, a malformed environment setting
expect skin-bad-out-ext 2 "cannot write '.xyz'" -- "$D" skin "$rig" --time 0.5 --out "$tmp/x.xyz"
expect skin-anim-past 2 "--anim '7'" -- "$D" skin "$rig" --anim 7 --out "$tmp/x.obj"
expect skin-bad-env-backend 2 "DF_BACKEND='bogus'" -- env DF_BACKEND=bogus "$D" skin "$rig" --time 0.5
expect arap-bad-out-ext 2 "cannot write '.xyz'" -- "$D" arap "$tmp/demo/demo_lbs_0000.obj" --handles "$tmp/none.txt" --out "$tmp/a.xyz"
check usage-no-output -- test ! -e "$tmp/x.xyz" -a ! -e "$tmp/x.obj" -a ! -e "$tmp/a.xyz"
check skin-no-stray-temp -- test -z "$(ls -a "$tmp" | grep '\.tmp')"
check skin-quiet-silent -- test -z "$("$D" skin "$rig" --frames 0:2 --quiet --out "$tmp/q_%04d.obj" 2>&1)"
# bad files: a non-zero exit, a message naming the element, no output file
z48=AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA
tri() { # tri ACCESSOR_COUNT VIEW_LENGTH EXTRA_JSON
  printf '{"asset":{"version":"2.0"}%s,"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}],' "$3"
  printf '"accessors":[{"bufferView":0,"componentType":5126,"count":%s,"type":"VEC3"}],' "$1"
  printf '"bufferViews":[{"buffer":0,"byteLength":%s}],"buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,%s"}]}\n' "$2" "$z48"
}
tri 3 36 "" > "$tmp/ok.gltf"
tri 4 36 "" > "$tmp/acc.gltf"
tri 3 40 "" > "$tmp/view.gltf"
tri 3 36 ',"extensionsRequired":["EXT_meshopt_compression"],"extensionsUsed":["EXT_meshopt_compression"]' > "$tmp/ext.gltf"
tri 3 36 "" | sed 's/"asset"/"asset" "asset"/' > "$tmp/json.gltf"
tri 3 36 "" | sed 's/"uri":"[^"]*"/"uri":"nope.bin"/' > "$tmp/extbuf.gltf"
head -c 100 "$rig" > "$tmp/trunc.glb"
expect gltf-ok 0 "draws +1 \(3 vertices, 1 triangles\)" -- "$D" info "$tmp/ok.gltf"
expect gltf-accessor-range 1 "accessor 0: byteOffset \+ stride\*\(count-1\) \+ 12 = 48 exceeds bufferView 0 length 36" -- "$D" skin "$tmp/acc.gltf" --out "$tmp/bad1.obj"
expect gltf-view-range 1 "bufferView 0: byteOffset \+ byteLength = 40 exceeds buffer 0 length 36" -- "$D" skin "$tmp/view.gltf" --out "$tmp/bad2.obj"
expect gltf-required-ext 1 "extension 'EXT_meshopt_compression' is required" -- "$D" skin "$tmp/ext.gltf" --out "$tmp/bad3.obj"
expect gltf-invalid-json 1 "parse error" -- "$D" skin "$tmp/json.gltf" --out "$tmp/bad4.obj"
expect gltf-missing-buffer 1 "nope.bin" -- "$D" skin "$tmp/extbuf.gltf" --out "$tmp/bad5.obj"
expect gltf-truncated-glb 1 "trunc.glb" -- "$D" skin "$tmp/trunc.glb" --out "$tmp/bad6.glb"
check gltf-bad-no-output -- test ! -e "$tmp/bad1.obj" -a ! -e "$tmp/bad2.obj" -a ! -e "$tmp/bad3.obj" -a ! -e "$tmp/bad4.obj" -a ! -e "$tmp/bad5.obj" -a ! -e "$tmp/bad6.glb"
check gltf-no-temp-files -- test -z "$(ls -a "$tmp" | grep '\.tmp')"
# a buffer uri leaving the asset's folder is refused unless the user allows it
mkdir -p "$tmp/asset"
printf '\0\0\0\0\0\0\0\0\0\0\0\0\0\0\200\77\0\0\0\0\0\0\200\77\0\0\0\0\0\0\0\0\0\0\200\77' > "$tmp/outside.bin"
tri 3 36 "" | sed 's|"uri":"[^"]*"|"uri":"../outside.bin"|' > "$tmp/asset/escape.gltf"
expect gltf-uri-escape 1 "uri '../outside.bin' leaves the asset's folder" -- "$D" skin "$tmp/asset/escape.gltf" --out "$tmp/bad7.obj"
expect gltf-uri-escape-info 1 "leaves the asset's folder" -- "$D" info "$tmp/asset/escape.gltf"
check gltf-uri-escape-no-output -- test ! -e "$tmp/bad7.obj"
expect gltf-uri-allowed 0 "wrote" -- "$D" skin "$tmp/asset/escape.gltf" --allow-outside-paths --out "$tmp/outside.obj"
check gltf-uri-allowed-data -- test "$(grep -c '^v ' "$tmp/outside.obj")" -eq 3
expect gltf-uri-allowed-info 0 "draws +1 \(3 vertices" -- "$D" info --allow-outside-paths "$tmp/asset/escape.gltf"
# info runs the checks skin runs: all-zero weights load but cannot be skinned
{ printf '\0\0\0\0\0\0\0\0\0\0\0\0\0\0\200\77\0\0\0\0\0\0\0\0\0\0\0\0\0\0\200\77\0\0\0\0'
  head -c 60 /dev/zero; } > "$tmp/zw.bin"
zw=$(base64 -w0 "$tmp/zw.bin")
printf '{"asset":{"version":"2.0"},"scenes":[{"nodes":[0,1]}],"nodes":[{"mesh":0,"skin":0},{"name":"j"}],"skins":[{"joints":[1]}],' > "$tmp/zw.gltf"
printf '"meshes":[{"primitives":[{"attributes":{"POSITION":0,"JOINTS_0":1,"WEIGHTS_0":2}}]}],' >> "$tmp/zw.gltf"
printf '"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"},{"bufferView":1,"componentType":5121,"count":3,"type":"VEC4"},{"bufferView":2,"componentType":5126,"count":3,"type":"VEC4"}],' >> "$tmp/zw.gltf"
printf '"bufferViews":[{"buffer":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":12},{"buffer":0,"byteOffset":48,"byteLength":48}],' >> "$tmp/zw.gltf"
printf '"buffers":[{"byteLength":96,"uri":"data:application/octet-stream;base64,%s"}]}\n' "$zw" >> "$tmp/zw.gltf"
expect info-zero-weights 1 "posing +refused: DF_ERR_ZERO_WEIGHTS" -- "$D" info "$tmp/zw.gltf"
expect skin-zero-weights 1 "DF_ERR_ZERO_WEIGHTS" -- "$D" skin "$tmp/zw.gltf" --out "$tmp/zw.obj"
expect info-rig-poses 0 "posing +the rest pose skins and morphs cleanly" -- "$D" info "$rig"
# an allocation bomb: 250M vertices without a bufferView in 300 bytes
printf '{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}],"accessors":[{"componentType":5126,"count":250000000,"type":"VEC3"}]}' > "$tmp/bomb.gltf"
expect gltf-bomb 1 "250000000 elements without a bufferView" -- "$D" info "$tmp/bomb.gltf"

# deform arap on the demo's cylinder (3120 vertices, 65 rings of 48)
cyl="$tmp/demo/demo_lbs_0000.obj"
printf '# bottom ring fixed, top ring turned 60 degrees\nfixed 0-47\nrotate 3072-3119 0 0 1 60 0 2 0\n' > "$tmp/h.txt"
printf 'fixed 0-47\nmove 3072 0 2.5 0\nshove 7\n' > "$tmp/h-syntax.txt"
printf 'fixed 0-47\nsh\033[2Jove 7\n' > "$tmp/h-ctl.txt"
printf 'fixed 0-47 5000\n' > "$tmp/h-range.txt"
printf 'fixed 0-47\nfixed 40\n' > "$tmp/h-twice.txt"
printf '# nothing\n' > "$tmp/h-empty.txt"
printf 'fixed 3072-3119\n' > "$tmp/h-zero.txt"
expect arap-help 0 "usage: deform arap" -- "$D" arap --help
expect arap-no-out 2 "--out OUT is required" -- "$D" arap "$cyl" --handles "$tmp/h.txt"
expect arap-iters-and-tol 2 "exclude each other" -- "$D" arap "$cyl" --handles "$tmp/h.txt" --iters 3 --tol 1e-3 --out "$tmp/a.obj"
expect arap-bad-energy 2 "--energy 'soft'" -- "$D" arap "$cyl" --handles "$tmp/h.txt" --energy soft --out "$tmp/a.obj"
expect arap-runs 0 "energy change below tolerance.*wrote" -- "$D" arap "$cyl" --handles "$tmp/h.txt" --tol 1e-3 --out "$tmp/arap.obj"
check arap-output -- test "$(grep -c '^v ' "$tmp/arap.obj")" -eq 3120 -a "$(grep -c '^f ' "$tmp/arap.obj")" -eq 6144
expect arap-progress 0 "iteration +1 +energy" -- "$D" arap "$cyl" --handles "$tmp/h.txt" --iters 2 --energy rims --out "$tmp/arap2.ply"
expect arap-fixed-count 0 "2 iterations \(fixed count\)" -- "$D" arap "$cyl" --handles "$tmp/h.txt" --iters 2 --out "$tmp/arap2.ply"
expect arap-inexact 0 "global steps stopped at --cg-iters" -- "$D" arap "$cyl" --handles "$tmp/h.txt" --iters 3 --cg-iters 2 --cg-tol 1e-12 --cg-reduction 1e-9 --out "$tmp/arap5.obj"
expect arap-reference 0 "wrote" -- "$D" arap "$cyl" --handles "$tmp/h.txt" --iters 2 --backend reference --out "$tmp/arap3.obj"
expect arap-zero 0 "2 iterations \(fixed count\), energy [0-9.e+-]+ -> [0-9.e+-]+, 0 CG iterations" -- "$D" arap "$cyl" --handles "$tmp/h-zero.txt" --iters 2 --out "$tmp/arap4.obj"
# every vertex a handle: nothing to solve is success on both backends, and
# the output is the handles' targets (here: the mesh moved by 1 in x)
printf 'offset 0-3119 1 0 0\n' > "$tmp/h-all.txt"
for b in opencl reference; do
  expect arap-all-handles-$b 0 "0 CG iterations.*wrote" -- "$D" arap "$cyl" --handles "$tmp/h-all.txt" --backend $b --out "$tmp/all-$b.obj"
  check arap-all-handles-$b-moved -- test "$(paste -d' ' "$cyl" "$tmp/all-$b.obj" | awk '$1 == "v" { n++; d = $6 - $2 - 1; if (d < 0) d = -d; if (d > m) m = d } END { print (n == 3120 && m < 1e-6) ? "ok" : n " vertices, max " m }')" = ok
  expect lap-all-handles-$b 0 "0 unknowns.*wrote" -- "$D" laplacian "$cyl" --handles "$tmp/h-all.txt" --backend $b --out "$tmp/lall-$b.obj"
done
expect arap-handles-syntax 1 "h-syntax.txt:3: unknown directive 'shove'" -- "$D" arap "$cyl" --handles "$tmp/h-syntax.txt" --out "$tmp/bad-a1.obj"
expect arap-handles-control-bytes 1 "h-ctl.txt:2: unknown directive 'sh\\\\x1b\\[2Jove'" -- "$D" arap "$cyl" --handles "$tmp/h-ctl.txt" --out "$tmp/bad-a6.obj"
expect arap-handles-range 1 "h-range.txt:1: vertex 5000 is not below the vertex count 3120" -- "$D" arap "$cyl" --handles "$tmp/h-range.txt" --out "$tmp/bad-a2.obj"
expect arap-handles-twice 1 "h-twice.txt:2: vertex 40 is given twice \(first on line 1\)" -- "$D" arap "$cyl" --handles "$tmp/h-twice.txt" --out "$tmp/bad-a3.obj"
expect arap-handles-empty 1 "no handles in the file" -- "$D" arap "$cyl" --handles "$tmp/h-empty.txt" --out "$tmp/bad-a4.obj"
expect arap-handles-missing 1 "cannot open" -- "$D" arap "$cyl" --handles "$tmp/nope.txt" --out "$tmp/bad-a5.obj"
check arap-bad-no-output -- test ! -e "$tmp/bad-a1.obj" -a ! -e "$tmp/bad-a2.obj" -a ! -e "$tmp/bad-a3.obj" -a ! -e "$tmp/bad-a4.obj" -a ! -e "$tmp/bad-a5.obj"

# deform laplacian on the same cylinder and handles
expect lap-help 0 "usage: deform laplacian" -- "$D" laplacian --help
expect lap-naive 0 "uniform naive editing, hard handles.*wrote" -- "$D" laplacian "$cyl" --handles "$tmp/h.txt" --out "$tmp/lap.obj"
check lap-output -- test "$(grep -c '^v ' "$tmp/lap.obj")" -eq 3120
expect lap-ri 0 "cotan rotation-invariant editing, soft handles" -- "$D" laplacian "$cyl" --handles "$tmp/h.txt" --rotation-invariant --cotan --soft 5 --out "$tmp/lap2.ply"
expect lap-reference 0 "wrote" -- "$D" laplacian "$cyl" --handles "$tmp/h.txt" --rotation-invariant --backend reference --out "$tmp/lap3.obj"
expect lap-bad-soft 2 "--soft '-1'" -- "$D" laplacian "$cyl" --handles "$tmp/h.txt" --soft -1 --out "$tmp/bad-l.obj"
expect lap-bad-handles 1 "h-range.txt:1: vertex 5000" -- "$D" laplacian "$cyl" --handles "$tmp/h-range.txt" --out "$tmp/bad-l.obj"
check lap-bad-no-output -- test ! -e "$tmp/bad-l.obj"

# deform interpolate: two triangles in the plane turned by 90 degrees, and a
# tetrahedron turned by 90 degrees about z
printf 'v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n' > "$tmp/sqa.obj"
printf 'v 0 0 0\nv 0 1 0\nv -1 1 0\nv -1 0 0\nf 1 2 3\nf 1 3 4\n' > "$tmp/sqb.obj"
printf 'v 0 0 0\nv 0 1 0\nv -1 1 0\nv -1 0 0\nf 1 2 3\n' > "$tmp/sqc.obj"
printf 'v 0 0 0\nv 1 0 0\nv 1 1 0.5\nv 0 1 0\nf 1 2 3\nf 1 3 4\n' > "$tmp/sqz.obj"
printf 'tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 3\n' > "$tmp/ta.tet"
printf 'tet 1\nvertices 4\n0 0 0\n0 1 0\n-1 0 0\n0 0 1\ntets 1\n0 1 2 3\n' > "$tmp/tb.tet"
printf 'tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 7\n' > "$tmp/tbad.tet"
expect interp-help 0 "usage: deform interpolate" -- "$D" interpolate --help
expect interp-2d 0 "triangles \(2D\).*wrote" -- "$D" interpolate "$tmp/sqa.obj" "$tmp/sqb.obj" --t 0.5 --out "$tmp/sqh.obj"
# halfway is the square turned by 45 degrees: vertex 2 at (cos 45, sin 45)
check interp-2d-half -- test "$(sed -n 3p "$tmp/sqh.obj" | awk '{printf "%.4f %.4f", $2, $3}')" = "0.7071 0.7071"
expect interp-3d 0 "tetrahedra.*wrote" -- "$D" interpolate "$tmp/ta.tet" "$tmp/tb.tet" --t 0.5 --out "$tmp/th.tet"
check interp-3d-half -- test "$(sed -n 5p "$tmp/th.tet" | awk '{printf "%.4f %.4f %.4f", $1, $2, $3}')" = "0.7071 0.7071 0.0000"
expect interp-t1 0 "wrote" -- "$D" interpolate "$tmp/ta.tet" "$tmp/tb.tet" --t 1 --out "$tmp/t1.tet" --backend reference
check interp-t1-is-b -- test "$(sed -n 4,7p "$tmp/t1.tet" | awk '{printf "%.4f %.4f %.4f;", $1, $2, $3}')" = "0.0000 0.0000 0.0000;0.0000 1.0000 0.0000;-1.0000 0.0000 0.0000;0.0000 0.0000 1.0000;"
expect interp-no-t 2 "--t T is required" -- "$D" interpolate "$tmp/sqa.obj" "$tmp/sqb.obj" --out "$tmp/x.obj"
expect interp-mixed 2 "all be .tet files" -- "$D" interpolate "$tmp/ta.tet" "$tmp/sqb.obj" --t 0.5 --out "$tmp/x.obj"
expect interp-different 1 "do not have the same triangles" -- "$D" interpolate "$tmp/sqa.obj" "$tmp/sqc.obj" --t 0.5 --out "$tmp/bad-i1.obj"
expect interp-off-plane 1 "vertex 2 is off the z = 0 plane" -- "$D" interpolate "$tmp/sqz.obj" "$tmp/sqb.obj" --t 0.5 --out "$tmp/bad-i2.obj"
expect interp-bad-tet 1 "tbad.tet:8: tet 0: vertex 7 is not below the vertex count 4" -- "$D" interpolate "$tmp/ta.tet" "$tmp/tbad.tet" --t 0.5 --out "$tmp/bad-i3.tet"
check interp-bad-no-output -- test ! -e "$tmp/bad-i1.obj" -a ! -e "$tmp/bad-i2.obj" -a ! -e "$tmp/bad-i3.tet"

# deform rbf: f = 1 + x + 2y at five points, thin plate with its linear tail
printf '# x y f\n0 0 1\n1 0 2\n0 1 3\n1 1 4\n0.5 0.5 2.5\n' > "$tmp/pts.txt"
printf '0.25 0.75\n0.5 0.1\n' > "$tmp/qs.txt"
printf '0 0 1\n1 0 2\n0 0 3\n' > "$tmp/dup.txt"
printf '0 0 1\n1 0\n' > "$tmp/ragged.txt"
expect rbf-help 0 "usage: deform rbf" -- "$D" rbf --help
expect rbf-fit 0 "5 centers in 2D, 1 values each, thin-plate" -- "$D" rbf --points "$tmp/pts.txt" --dim 2 --queries "$tmp/qs.txt" --out "$tmp/rbf.txt" --kernel thin-plate
check rbf-linear-exact -- test "$(awk '{printf "%.5f;", $1}' "$tmp/rbf.txt")" = "2.75000;1.70000;"
expect rbf-duplicate 1 "centers 0 and 2 coincide" -- "$D" rbf --points "$tmp/dup.txt" --dim 2 --queries "$tmp/qs.txt" --out "$tmp/bad-r1.txt"
expect rbf-not-cpd 1 "needs a polynomial tail of degree >= 1" -- "$D" rbf --points "$tmp/pts.txt" --dim 2 --queries "$tmp/qs.txt" --out "$tmp/bad-r2.txt" --kernel thin-plate --tail none
expect rbf-ragged 1 "ragged.txt:2: 2 numbers, earlier lines have 3" -- "$D" rbf --points "$tmp/ragged.txt" --dim 2 --queries "$tmp/qs.txt" --out "$tmp/bad-r3.txt"
expect rbf-bad-kernel 2 "--kernel 'cubic'" -- "$D" rbf --points "$tmp/pts.txt" --dim 2 --queries "$tmp/qs.txt" --out "$tmp/bad-r4.txt" --kernel cubic
check rbf-bad-no-output -- test ! -e "$tmp/bad-r1.txt" -a ! -e "$tmp/bad-r2.txt" -a ! -e "$tmp/bad-r3.txt" -a ! -e "$tmp/bad-r4.txt"

# deform smpl: the synthetic body, its file, a bent elbow, bad input
expect smpl-help 0 "usage: deform smpl" -- "$D" smpl --help
expect smpl-write-model 0 "" -- "$D" smpl --synthetic --write-model "$tmp/body.dfbody" -q
expect smpl-pose 0 "7168 vertices, 24 joints" -- "$D" smpl --model "$tmp/body.dfbody" --betas 0 --joint 18=0,0,1.5707963 --out "$tmp/body.obj" --joints-out "$tmp/joints.txt"
check smpl-obj -- grep -q "^# 7168 vertices" "$tmp/body.obj"
check smpl-wrist -- test "$(sed -n 21p "$tmp/joints.txt" | awk '{printf "%.4f %.4f %.4f", $1, $2, $3}')" = "0.4500 1.6700 0.0000"
head -c 100 "$tmp/body.dfbody" > "$tmp/short.dfbody"
expect smpl-truncated 1 "truncated or padded" -- "$D" smpl --model "$tmp/short.dfbody" --out "$tmp/bad-s1.obj"
expect smpl-bad-pose 2 "expected exactly 72" -- "$D" smpl --synthetic --pose 1,2,3 --out "$tmp/bad-s2.obj"
expect smpl-bad-joint 2 "--joint '24=0,0,1'" -- "$D" smpl --synthetic --joint 24=0,0,1 --out "$tmp/bad-s3.obj"
check smpl-bad-no-output -- test ! -e "$tmp/bad-s1.obj" -a ! -e "$tmp/bad-s2.obj" -a ! -e "$tmp/bad-s3.obj"
expect smpl-unwritable-mesh 1 "" -- "$D" smpl --synthetic --joints-out "$tmp/bad-s4.txt" --out /proc/libdeform-no-such-dir/b.obj
check smpl-unwritable-no-side-file -- test ! -e "$tmp/bad-s4.txt" -a ! -e "$tmp/bad-s4.txt.tmp"

# deform morph / face-fit: the synthetic face rig, morphs from glTF and from meshes, a fit
expect face-write 0 "" -- "$D" face-fit --write-synthetic "$tmp/face.glb" --resolution 16 --identities 3
expect face-info 0 "55 morph targets" -- "$D" info "$tmp/face.glb"
expect morph-help 0 "usage: deform morph" -- "$D" morph --help
expect morph-base 0 "0 of 55 targets active" -- "$D" morph "$tmp/face.glb" --out "$tmp/face0.obj"
expect morph-jaw 0 "1 of 55 targets active" -- "$D" morph "$tmp/face.glb" --set jawOpen=1 --out "$tmp/jaw.obj"
expect morph-half-gltf 0 "" -- "$D" morph "$tmp/face.glb" --set jawOpen=0.5 --out "$tmp/half1.obj" -q
expect morph-half-mesh 0 "1 of 1 targets active" -- "$D" morph "$tmp/face0.obj" --target "$tmp/jaw.obj=0.5" --out "$tmp/half2.obj"
check morph-mesh-equals-gltf -- test "$(paste -d' ' "$tmp/half1.obj" "$tmp/half2.obj" | awk '$1 == "v" { n++; for (k = 2; k <= 4; ++k) { d = $k - $(k + 4); if (d < 0) d = -d; if (d > m) m = d } } END { print (n > 0 && m < 2e-6) ? "ok" : n " vertices, max " m }')" = ok
# mesh targets: the normals are recomputed from the morphed surface (the
# base's were kept: 1.47 off DQS's normals of frame 1; recomputed 0.37, the
# largest at the open ends)
expect morph-mesh-normals 0 "1 of 1 targets active" -- "$D" morph "$tmp/demo/demo_dqs_0000.obj" --target "$tmp/demo/demo_dqs_0001.obj=1" --out "$tmp/mn.obj"
check morph-mesh-normals-follow -- test "$(paste -d' ' "$tmp/mn.obj" "$tmp/demo/demo_dqs_0001.obj" | awk '$1 == "vn" { n++; d = 0; for (k = 2; k <= 4; ++k) { x = $k - $(k + 4); d += x * x } d = sqrt(d); if (d > m) m = d } END { print (n == 3120 && m < 0.5) ? "ok" : n " normals, max " m }')" = ok
expect morph-mismatch 1 "targets must correspond vertex by vertex" -- "$D" morph "$tmp/face0.obj" --target "$tmp/body.obj=1" --out "$tmp/bad-m1.obj"
expect morph-unknown-target 2 "no morph target of that name or index" -- "$D" morph "$tmp/face.glb" --set jawClosed=1 --out "$tmp/bad-m2.obj"
expect morph-bad-set 2 "expected NAME=W" -- "$D" morph "$tmp/face.glb" --set jawOpen --out "$tmp/bad-m3.obj"
expect face-fit 0 "rms [0-9.e-]+ at 256 points" -- "$D" face-fit --rig "$tmp/face.glb" --target "$tmp/jaw.obj" --out "$tmp/w.txt" --mesh-out "$tmp/fit.obj"
check face-fit-jaw -- test "$(awk '$1 == "jawOpen" { print ($2 > 0.999 && $2 <= 1) ? "ok" : $2 }' "$tmp/w.txt")" = ok
check face-fit-others -- test "$(awk '!/^#/ && $1 != "jawOpen" { n++; a = $2 < 0 ? -$2 : $2; if (a > m) m = a } END { print (n == 54 && m < 1e-3) ? "ok" : n " weights, max " m }' "$tmp/w.txt")" = ok
printf "3\n40\n77\n" > "$tmp/lm.txt"
expect face-fit-underdetermined 1 "3 landmarks give 9 equations for 55 unknowns" -- "$D" face-fit --rig "$tmp/face.glb" --target "$tmp/jaw.obj" --landmarks "$tmp/lm.txt" --out "$tmp/bad-f1.txt"
expect face-fit-regularized 0 "at 3 points" -- "$D" face-fit --rig "$tmp/face.glb" --target "$tmp/jaw.obj" --landmarks "$tmp/lm.txt" --identity-reg 0.01 --expression-reg 0.01 --out "$tmp/w3.txt"
# a mesh target is indexed by vertex, whatever the landmarks' order: every
# vertex listed backwards (read as one point per landmark before: rms 0.16)
awk 'BEGIN { for (v = 255; v >= 0; --v) print v }' > "$tmp/lm-all.txt"
expect face-fit-all-landmarks 0 "rms [0-9.]+e-(0[6-9]|[1-9][0-9]) at 256 points" -- "$D" face-fit --rig "$tmp/face.glb" --target "$tmp/jaw.obj" --landmarks "$tmp/lm-all.txt" --out "$tmp/w4.txt"
check face-fit-all-landmarks-jaw -- test "$(awk '$1 == "jawOpen" { print ($2 > 0.999 && $2 <= 1) ? "ok" : $2 }' "$tmp/w4.txt")" = ok
# --identity-bound 0 holds the identity at the mean face (it meant the default 3)
expect morph-identity 0 "" -- "$D" morph "$tmp/face.glb" --set identity_00=1 --set jawOpen=1 --out "$tmp/idjaw.obj" -q
expect face-fit-hold-identity 0 "rms" -- "$D" face-fit --rig "$tmp/face.glb" --target "$tmp/idjaw.obj" --identity-bound 0 --out "$tmp/w5.txt"
check face-fit-hold-identity-zero -- test "$(awk '/^identity_/ { n++; if ($2 != 0) bad++ } END { print (n == 3 && !bad) ? "ok" : n " identities, " bad " non-zero" }' "$tmp/w5.txt")" = ok
expect face-fit-free-identity 0 "rms" -- "$D" face-fit --rig "$tmp/face.glb" --target "$tmp/idjaw.obj" --out "$tmp/w6.txt"
check face-fit-free-identity-found -- test "$(awk '$1 == "identity_00" { print ($2 > 0.99 && $2 < 1.01) ? "ok" : $2 }' "$tmp/w6.txt")" = ok
expect face-fit-count-mismatch 1 "the rig 256 vertices" -- "$D" face-fit --rig "$tmp/face.glb" --target "$tmp/body.obj" --out "$tmp/bad-f2.txt"
check morph-face-bad-no-output -- test ! -e "$tmp/bad-m1.obj" -a ! -e "$tmp/bad-m2.obj" -a ! -e "$tmp/bad-m3.obj" -a ! -e "$tmp/bad-f1.txt" -a ! -e "$tmp/bad-f2.txt"

# deform psd: the demo rig's bulge as the corrective of a bent bone1
RIG="$tmp/demo/demo_rig.glb"
printf "drivers bone1\nexample - bone1=0,0,0,1\nexample bulge bone1=0,0,0.5,0.8660254\n" > "$tmp/ex.txt"
expect psd-help 0 "usage: deform psd" -- "$D" psd --help
expect psd-at-example 0 "2 examples over 1 drivers \(per shape\)" -- "$D" psd "$RIG" --examples "$tmp/ex.txt" --joint bone1=0,0,0.5,0.8660254 --out "$tmp/psd1.obj" --weights-out "$tmp/psdw.txt"
check psd-weights-unit -- test "$(awk '{ v = $1 + 0; if (v < 0) v = -v; printf "%.5f;", v }' "$tmp/psdw.txt")" = "0.00000;1.00000;"
expect psd-at-rest 0 "" -- "$D" psd "$RIG" --examples "$tmp/ex.txt" --out "$tmp/psd0.obj" --weights-out "$tmp/psdw0.txt" -q
check psd-weights-rest -- test "$(awk '{ v = $1 + 0; if (v < 0) v = -v; printf "%.5f;", v }' "$tmp/psdw0.txt")" = "1.00000;0.00000;"
expect psd-per-vertex 0 "per vertex" -- "$D" psd "$RIG" --examples "$tmp/ex.txt" --anim bend --time 0.5 --per-vertex --out "$tmp/psd2.obj"
printf "drivers bone1\nexample bulgy bone1=0,0,0,1\n" > "$tmp/ex-bad1.txt"
printf "example bulge bone1=0,0,0,1\n" > "$tmp/ex-bad2.txt"
printf "drivers bone1\nexample bulge bone0=0,0,0,1\n" > "$tmp/ex-bad3.txt"
printf "drivers bone1\nexample - bone1=0,0,0,1\nexample bulge bone1=0,0,0,1\n" > "$tmp/ex-bad4.txt"
expect psd-unknown-target 1 "ex-bad1.txt:2: target 'bulgy'" -- "$D" psd "$RIG" --examples "$tmp/ex-bad1.txt" --out "$tmp/bad-p1.obj"
expect psd-no-drivers 1 "ex-bad2.txt:1: 'example' before the 'drivers' line" -- "$D" psd "$RIG" --examples "$tmp/ex-bad2.txt" --out "$tmp/bad-p2.obj"
expect psd-not-driver 1 "node 'bone0' is not a driver" -- "$D" psd "$RIG" --examples "$tmp/ex-bad3.txt" --out "$tmp/bad-p3.obj"
expect psd-same-pose 1 "coincide" -- "$D" psd "$RIG" --examples "$tmp/ex-bad4.txt" --out "$tmp/bad-p4.obj"
check psd-bad-no-output -- test ! -e "$tmp/bad-p1.obj" -a ! -e "$tmp/bad-p2.obj" -a ! -e "$tmp/bad-p3.obj" -a ! -e "$tmp/bad-p4.obj"
expect psd-unwritable-mesh 1 "" -- "$D" psd "$RIG" --examples "$tmp/ex.txt" --weights-out "$tmp/bad-p5.txt" --out /proc/libdeform-no-such-dir/p.obj
check psd-unwritable-no-side-file -- test ! -e "$tmp/bad-p5.txt" -a ! -e "$tmp/bad-p5.txt.tmp"

# The benchmark still runs (tiny sizes; its numbers are not checked).
expect bench-smoke 0 "lbs +opencl +1000 +4" -- "$BUILD/perf/bench_skin" --sizes 1000 --influences 4 --reps 2 --csv "$tmp/bench.csv"
check bench-csv -- test "$(head -n 1 "$tmp/bench.csv" | cut -d, -f1-4)" = "method,backend,vertices,influences"
expect bench-bad-args 2 "usage: bench_skin" -- "$BUILD/perf/bench_skin" --bogus
expect bench-solve-smoke 0 "^ +[0-9]+ +[0-9]+ \|" -- "$BUILD/perf/bench_solve" --sizes 600 --gap-max 0
expect bench-rbf-smoke 0 "gaussian +1000 queries x 50 centers" -- "$BUILD/perf/bench_rbf" --queries 1000 --centers 50
expect bench-blend-smoke 0 "blendshapes 2000 vertices x 5 dense targets" -- "$BUILD/perf/bench_blend" --vertices 2000 --targets 5
expect bench-body-smoke 0 "batch +3:" -- "$BUILD/perf/bench_body" --batches 1,3 --rings 3
expect bench-solve-bad-args 2 "usage: bench_solve" -- "$BUILD/perf/bench_solve" --bogus

# Device faults (cl/'s DF_FAULT switch): exit 3 with the OpenCL error
# named, and no output file
expect fault-build 3 "DF_ERR_KERNEL_BUILD: .*injected by DF_FAULT" -- env DF_FAULT=build:1 "$D" demo --no-write --frames 2 --backend opencl
expect fault-read 3 "DF_ERR_OPENCL: .*CL_OUT_OF_RESOURCES" -- env DF_FAULT=read:1 "$D" skin "$rig" --time 0.5 --backend opencl --out "$tmp/fault1.obj"
expect fault-alloc 3 "DF_ERR_OPENCL: .*CL_MEM_OBJECT_ALLOCATION_FAILURE" -- env DF_FAULT=alloc:3 "$D" arap "$cyl" --handles "$tmp/h.txt" --iters 2 --backend opencl --out "$tmp/fault2.obj"
expect fault-enqueue 3 "DF_ERR_OPENCL: .*CL_OUT_OF_RESOURCES" -- env DF_FAULT=enqueue:5 "$D" laplacian "$cyl" --handles "$tmp/h.txt" --backend opencl --out "$tmp/fault3.obj"
check fault-no-output -- test ! -e "$tmp/fault1.obj" -a ! -e "$tmp/fault2.obj" -a ! -e "$tmp/fault3.obj"

# --help is generated from each command's option table: every option it
# lists is one the parser takes (none answers "unknown option"), and the
# defaults it prints are the library's named constants (host/deform.h).
help_takes_its_options() {
  for c in demo devices info skin arap laplacian interpolate rbf morph psd face-fit smpl ffd cage weights; do
    for o in $("$D" $c --help | sed -n 's/^  \(--[a-z-]*\).*/\1/p'); do
      [ "$o" = --help ] && continue
      # a trailing unknown option makes every run stop at parsing
      if "$D" $c $o x --zz-unknown 2>&1 | grep -q "unknown option '$o'"; then
        echo "$c --help lists $o, which it refuses"; return 1
      fi
    done
  done
}
check help-lists-taken-options -- help_takes_its_options
lib_default() { sed -n "s/^#define $1 \([^ ]*\).*/\1/p" host/deform.h; }
check help-arap-tol-default -- test -n "$(lib_default DF_ARAP_DEFAULT_ENERGY_TOLERANCE)" -a -n "$("$D" arap --help | grep -- "--tol E.*(default $(lib_default DF_ARAP_DEFAULT_ENERGY_TOLERANCE))")"
check help-arap-cg-iters-default -- test -n "$("$D" arap --help | grep -A1 -- "--cg-iters N" | grep "(default $(lib_default DF_ARAP_DEFAULT_CG_MAX_ITERATIONS))")"
check help-arap-reduction-default -- test -n "$("$D" arap --help | grep -- "--cg-reduction R.*(default $(lib_default DF_ARAP_DEFAULT_CG_REDUCTION))")"
check help-laplacian-cg-default -- test -n "$("$D" laplacian --help | grep -- "--cg-tol E.*(default $(lib_default DF_LAPEDIT_DEFAULT_CG_TOLERANCE))")"
check help-face-bound-default -- test -n "$("$D" face-fit --help | grep -A1 -- "--identity-bound B" | grep "(default $(lib_default DF_FACE_DEFAULT_IDENTITY_BOUND))")"
expect option-needs-value 2 "--out needs a value" -- "$D" skin x.glb --out
expect option-no-arguments 2 "deform demo: takes no arguments besides options \('extra'\)" -- "$D" demo extra
expect option-too-many 2 "deform interpolate: at most 2 shapes \('c.obj' is one too many\)" -- "$D" interpolate a.obj b.obj c.obj --t 0.5 --out x.obj
expect option-one-file 2 "deform info: one file at a time \('a.obj' and 'b.obj'\)" -- "$D" info a.obj b.obj
expect option-bad-int 2 "--frames '1': expected a whole number in 2..10000" -- "$D" demo --frames 1 --no-write

# deform ffd: a rest lattice reproduces the mesh, a moved corner moves it, glTF in and out
tube="$tmp/demo/demo_lbs_0000.obj"
# largest |difference| of the 'v' lines of two OBJ files with the same vertices
obj_diff() { awk '$1 == "v" { n++; if (FNR == NR) { x[n] = $2; y[n] = $3; z[n] = $4 } else { m++; d = $2 - x[m]; if (d < 0) d = -d; if (d > w) w = d; d = $3 - y[m]; if (d < 0) d = -d; if (d > w) w = d; d = $4 - z[m]; if (d < 0) d = -d; if (d > w) w = d } } END { printf "%.3g\n", w }' "$1" "$2"; }
expect ffd-help 0 "usage: deform ffd" -- "$D" ffd --help
expect ffd-make 0 "the rest bernstein lattice 3 x 2 x 3 \(48 control points\) around 3120 vertices" -- "$D" ffd "$tube" --make-lattice 3,2,3 --out "$tmp/rest.lat"
check ffd-lattice-file -- test "$(head -n 2 "$tmp/rest.lat" | tail -n 1)" = "ffd 3 2 3 bernstein" -a "$(grep -c '^[-0-9]' "$tmp/rest.lat")" -eq 48
expect ffd-identity 0 "3120 vertices by a 3 x 2 x 3 bernstein lattice, 0 outside \(keep\)" -- "$D" ffd "$tube" --lattice "$tmp/rest.lat" --out "$tmp/same.obj" --check
check ffd-identity-exact -- awk -v d="$(obj_diff "$tube" "$tmp/same.obj")" 'BEGIN { exit !(d < 2e-6) }'
# the last control point (corner i = L, j = M, k = N) moved by +1 in x
awk 'BEGIN { last = 0 } /^[-0-9]/ { last = NR } { line[NR] = $0 } END { for (i = 1; i <= NR; ++i) { if (i == last) { split(line[i], p, " "); printf "%.9g %s %s\n", p[1] + 1, p[2], p[3] } else print line[i] } }' "$tmp/rest.lat" > "$tmp/moved.lat"
expect ffd-moved 0 "3120 vertices" -- "$D" ffd "$tube" --lattice "$tmp/moved.lat" --out "$tmp/moved.obj"
check ffd-moved-moves -- awk -v d="$(obj_diff "$tube" "$tmp/moved.obj")" 'BEGIN { exit !(d > 0.01 && d < 1) }'
expect ffd-gltf 0 "ffd.glb: 3120 vertices" -- "$D" ffd "$rig" --lattice "$tmp/moved.lat" --out "$tmp/ffd.glb" --backend reference
"$D" ffd "$rig" --lattice "$tmp/moved.lat" --out "$tmp/moved_rig.obj" -q
"$D" skin "$tmp/ffd.glb" --out "$tmp/ffd_rest.obj" -q
expect ffd-gltf-info 0 "draws        1 \(3120 vertices, 6144 triangles\)" -- "$D" info "$tmp/ffd.glb"
# a glTF from a glTF keeps the rest: the skin and the animation still play
expect ffd-gltf-keeps-skin 0 "skin 0 \(2 joints, 4 influences per vertex\)" -- "$D" info "$tmp/ffd.glb"
expect ffd-gltf-keeps-anim 0 "0 'bend': 0.000 .. 2.000 s" -- "$D" info "$tmp/ffd.glb"
expect ffd-gltf-animates 0 "wrote" -- "$D" skin "$tmp/ffd.glb" --anim bend --time 1 --out "$tmp/ffd_bent.obj"
check ffd-gltf-rest-is-ffd -- awk -v d="$(obj_diff "$tmp/moved_rig.obj" "$tmp/ffd_rest.obj")" 'BEGIN { exit !(d < 1e-4) }'
expect ffd-bspline-make 0 "the rest bspline lattice 4 x 4 x 4" -- "$D" ffd "$tube" --make-lattice 4,4,4 --basis bspline --margin 0 --out "$tmp/bs.lat"
expect ffd-bspline 0 "0 outside \(extend\)" -- "$D" ffd "$tube" --lattice "$tmp/bs.lat" --outside extend --out "$tmp/bs.ply" --check

# deform cage: a 3D box cage around the tube, moved; a 2D square; mismatched and bad cages
printf 'v -0.4 -0.1 -0.4\nv 0.4 -0.1 -0.4\nv 0.4 2.1 -0.4\nv -0.4 2.1 -0.4\nv -0.4 -0.1 0.4\nv 0.4 -0.1 0.4\nv 0.4 2.1 0.4\nv -0.4 2.1 0.4\nf 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 3 4 8 7\nf 2 3 7 6\nf 4 1 5 8\n' > "$tmp/box.obj"
sed 's/^v -0.4 2.1 -0.4/v -0.1 2.4 -0.4/; s/^v -0.4 2.1 0.4/v -0.1 2.4 0.4/' "$tmp/box.obj" > "$tmp/box2.obj"
expect cage-help 0 "usage: deform cage" -- "$D" cage --help
expect cage-identity 0 "3120 vertices by a 3D cage of 8 vertices \(mvc\), weights in \[0" -- "$D" cage "$tube" --cage "$tmp/box.obj" --deformed "$tmp/box.obj" --out "$tmp/cage_same.obj" --check
check cage-identity-exact -- awk -v d="$(obj_diff "$tube" "$tmp/cage_same.obj")" 'BEGIN { exit !(d < 1e-5) }'
expect cage-moved 0 "3120 vertices" -- "$D" cage "$tube" --cage "$tmp/box.obj" --deformed "$tmp/box2.obj" --out "$tmp/cage_moved.obj" --weights-out "$tmp/cage_w.txt"
check cage-moved-moves -- awk -v d="$(obj_diff "$tube" "$tmp/cage_moved.obj")" 'BEGIN { exit !(d > 0.05 && d < 0.5) }'
check cage-weights-file -- test "$(grep -vc '^#' "$tmp/cage_w.txt")" -eq 3120 -a "$(sed -n 2p "$tmp/cage_w.txt" | wc -w)" -eq 8
check cage-weights-sum -- awk '!/^#/ { s = 0; for (i = 1; i <= NF; ++i) s += $i; if (s < 0.99999 || s > 1.00001) bad = 1 } END { exit bad }' "$tmp/cage_w.txt"
printf 'v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3 4\n' > "$tmp/sq.obj"
printf 'v -1 -1 0\nv 1 -1 0\nv 1.5 1.5 0\nv -1 1 0\nf 1 2 3 4\n' > "$tmp/sq2.obj"
printf 'v 0 0 0.5\nv 0.5 0 -0.5\nv 0 0.5 0\nf 1 2 3\n' > "$tmp/flat.obj"
expect cage-2d 0 "3 vertices by a 2D cage of 4 vertices \(wachspress\)" -- "$D" cage "$tmp/flat.obj" --cage "$tmp/sq.obj" --deformed "$tmp/sq2.obj" --coords wachspress --out "$tmp/flat2.obj"
check cage-2d-keeps-z -- test "$(awk '$1 == "v" { print $2, $4 }' "$tmp/flat2.obj" | tr '\n' ' ')" = "0.125 0.5 0.6875 -0.5 0.1875 0 "
expect cage-truncated 0 "the 4 largest kept, rest points reproduced to [0-9.e-]+" -- "$D" cage "$tube" --cage "$tmp/box.obj" --deformed "$tmp/box2.obj" --max-influences 4 --out "$tmp/cage4.obj"
expect cage-green 0 "3120 vertices by a 3D cage of 8 vertices \(green\)" -- "$D" cage "$tube" --cage "$tmp/box.obj" --deformed "$tmp/box2.obj" --coords green --out "$tmp/cage_green.obj" --weights-out "$tmp/cage_gw.txt"
check cage-green-columns -- test "$(sed -n 2p "$tmp/cage_gw.txt" | wc -w)" -eq 20
expect cage-harmonic 0 "3120 vertices by a 3D cage of 8 vertices \(harmonic\), weights in \[0" -- "$D" cage "$tube" --cage "$tmp/box.obj" --deformed "$tmp/box.obj" --coords harmonic --grid 16 --out "$tmp/cage_h.obj"
check cage-harmonic-identity -- awk -v d="$(obj_diff "$tube" "$tmp/cage_h.obj")" 'BEGIN { exit !(d < 0.15) }'
expect cage-gltf 0 "cage.glb: 3120 vertices by a 3D cage of 8 vertices \(mvc\)" -- "$D" cage "$rig" --cage "$tmp/box.obj" --deformed "$tmp/box2.obj" --out "$tmp/cage.glb"
expect cage-gltf-keeps-anim 0 "0 'bend': 0.000 .. 2.000 s" -- "$D" info "$tmp/cage.glb"
expect cage-mismatch 1 "must have the same vertices and faces" -- "$D" cage "$tube" --cage "$tmp/box.obj" --deformed "$tmp/sq.obj" --out "$tmp/no.obj"
check cage-mismatch-no-output -- test ! -e "$tmp/no.obj"

# deform weights: a skeleton from the rig's skin or a text file, point handles, quantised output, bad input
expect weights-help 0 "usage: deform weights" -- "$D" weights --help
expect weights-gltf-skeleton 0 "3120 vertices, 2 handles, biharmonic: weights in \[" -- "$D" weights "$tube" --skeleton "$rig" --out "$tmp/w.glb" --weights-out "$tmp/w.txt"
expect weights-gltf-info 0 "skin 0 \(2 joints, 4 influences per vertex\)" -- "$D" info "$tmp/w.glb"
expect weights-rest-pose 0 "" -- "$D" skin "$tmp/w.glb" --out "$tmp/w_rest.obj"
check weights-rest-pose-exact -- awk -v d="$(obj_diff "$tube" "$tmp/w_rest.obj")" 'BEGIN { exit !(d < 1e-5) }'
check weights-table -- test "$(grep -vc '^#' "$tmp/w.txt")" -eq 3120 -a "$(sed -n 3p "$tmp/w.txt" | wc -w)" -eq 2
check weights-table-sum -- awk '!/^#/ { s = 0; for (i = 1; i <= NF; ++i) s += $i; if (s < 0.9999 || s > 1.0001) bad = 1 } END { exit bad }' "$tmp/w.txt"
expect weights-anim-from 0 "retargeted 1 animation from .*demo_rig.glb onto 2 of 2 joints by name" -- "$D" weights "$tube" --skeleton "$rig" --anim-from "$rig" --out "$tmp/wa.glb"
expect weights-anim-info 0 "0 'bend': 0.000 .. 2.000 s \(2.000 s\), 6 channels" -- "$D" info "$tmp/wa.glb"
expect weights-anim-poses 0 "wrote" -- "$D" skin "$tmp/wa.glb" --anim bend --time 0.7 --out "$tmp/wa.obj"
expect weights-anim-needs-out 2 "--anim-from needs --out" -- "$D" weights "$tube" --skeleton "$rig" --anim-from "$rig" --weights-out "$tmp/no.txt"
printf '# two bones up the tube\njoint root - 0 0 0\njoint mid root 0 1 0\njoint tip mid 0 1.6 0\n' > "$tmp/skel.txt"
expect weights-text-skeleton 0 "3 joints, 8 per vertex \(unorm8\)" -- "$D" weights "$tube" --skeleton "$tmp/skel.txt" --method harmonic --max-influences 8 --quantise unorm8 --out "$tmp/w8.gltf"
expect weights-unorm8-loads 0 "skin 0 \(3 joints, 8 influences per vertex\)" -- "$D" info "$tmp/w8.gltf"
expect weights-unorm8-poses 0 "the rest pose skins and morphs cleanly" -- "$D" info "$tmp/w8.gltf"
expect weights-bbw 0 "ADMM: [0-9]+ iterations, primal residual" -- "$D" weights "$tube" --skeleton "$tmp/skel.txt" --method bbw --out "$tmp/wb.glb" --weights-out "$tmp/wb.txt"
check weights-bbw-bounds -- awk '!/^#/ { s = 0; for (i = 1; i <= NF; ++i) { s += $i; if ($i < 0 || $i > 1) bad = 1 } if (s < 0.999999 || s > 1.000001) bad = 1 } END { exit bad }' "$tmp/wb.txt"
# the direct solver (the default) and CG agree
expect weights-direct 0 "direct solves, residual" -- "$D" weights "$tube" --skeleton "$tmp/skel.txt" --weights-out "$tmp/wd.txt"
expect weights-cg 0 "CG: [0-9]+ iterations at most" -- "$D" weights "$tube" --skeleton "$tmp/skel.txt" --solver cg --weights-out "$tmp/wc.txt"
check weights-cg-agrees -- awk 'NR == FNR { if (!/^#/) a[FNR] = $0; next } !/^#/ { n = split(a[FNR], x, " "); for (i = 1; i <= n; ++i) { e = x[i] - $i; if (e < 0) e = -e; if (e > m) m = e } } END { exit !(m < 1e-5) }' "$tmp/wd.txt" "$tmp/wc.txt"
expect weights-bad-solver 2 "--solver" -- "$D" weights "$tube" --skeleton "$tmp/skel.txt" --solver lu --weights-out "$tmp/no-solver.txt"
check weights-bad-solver-no-file -- test ! -e "$tmp/no-solver.txt"
for m in nearest idw triharmonic; do
  expect weights-$m 0 "3 handles, $m: weights in" -- "$D" weights "$tube" --skeleton "$tmp/skel.txt" --method $m --weights-out "$tmp/w_$m.txt"
done
expect weights-geodesic 0 "3 handles, geodesic: weights in \[0, 1\]" -- "$D" weights "$tube" --skeleton "$tmp/skel.txt" --method geodesic --out "$tmp/wg.glb" --weights-out "$tmp/w_geodesic.txt"
expect weights-geodesic-poses 0 "wrote" -- "$D" skin "$tmp/wg.glb" --out "$tmp/wg.obj"
printf '0 0 0.5\n0 2 0.5\n' > "$tmp/pts.txt"
expect weights-handles 0 "handle 1 \(0 2 0.5\) is nearest to vertex" -- "$D" weights "$tube" --handles "$tmp/pts.txt" --method idw --weights-out "$tmp/wp.txt"
check weights-handles-columns -- test "$(sed -n 3p "$tmp/wp.txt" | wc -w)" -eq 2
# a 2 x 6 x 2 column of cubes (edge 0.4, 6 tets each) as a MEDIT .mesh: weights in the volume
awk 'BEGIN { nx = 2; ny = 6; nz = 2; h = 0.4; vx = nx + 1; vy = ny + 1;
  split("0 1 3 7 0 3 2 7 0 2 6 7 0 6 4 7 0 4 5 7 0 5 1 7", six, " ");
  printf "MeshVersionFormatted 1\nDimension 3\nVertices\n%d\n", vx * vy * (nz + 1);
  for (k = 0; k <= nz; ++k) for (j = 0; j <= ny; ++j) for (i = 0; i <= nx; ++i) printf "%g %g %g 0\n", (i - 1) * h, j * h, (k - 1) * h;
  printf "Tetrahedra\n%d\n", 6 * nx * ny * nz;
  for (k = 0; k < nz; ++k) for (j = 0; j < ny; ++j) for (i = 0; i < nx; ++i) {
    for (q = 0; q < 8; ++q) c[q] = (i + q % 2) + vx * ((j + int(q / 2) % 2) + vy * (k + int(q / 4))) + 1;
    for (t = 0; t < 6; ++t) printf "%d %d %d %d 0\n", c[six[4 * t + 1]], c[six[4 * t + 2]], c[six[4 * t + 3]], c[six[4 * t + 4]] }
  printf "End\n" }' > "$tmp/col.mesh"
printf 'joint root - 0 0 0\njoint mid root 0 1.2 0\n' > "$tmp/colskel.txt"
expect weights-tets 0 "63 vertices, 2 handles, bbw: weights in \[0, 1\]" -- "$D" weights "$tmp/col.mesh" --skeleton "$tmp/colskel.txt" --method bbw --out "$tmp/col.glb" --weights-out "$tmp/col.txt"
expect weights-tets-surface 0 "draws        1 \(63 vertices, 112 triangles\)" -- "$D" info "$tmp/col.glb"
check weights-tets-rows -- test "$(grep -vc '^#' "$tmp/col.txt")" -eq 63
expect weights-geodesic-tets 1 "geodesic weights are measured along a surface" -- "$D" weights "$tmp/col.mesh" --skeleton "$tmp/colskel.txt" --method geodesic --weights-out "$tmp/no_geo.txt"
check weights-geodesic-tets-nothing -- test ! -e "$tmp/no_geo.txt"
expect weights-usage 2 "give exactly one of --skeleton and --handles" -- "$D" weights "$tube" --out "$tmp/no.glb"
expect weights-not-gltf 2 "the skinned mesh is a .gltf or .glb" -- "$D" weights "$tube" --skeleton "$tmp/skel.txt" --out "$tmp/no.obj"
expect weights-anim-no-names 1 "no joint of the skeleton names one of its nodes" -- "$D" weights "$tube" --skeleton "$tmp/skel.txt" --anim-from "$rig" --out "$tmp/no.glb"
printf 'joint root - 0 0 0\njoint mid rot 0 1 0\n' > "$tmp/badskel.txt"
expect weights-bad-skeleton 1 "badskel.txt:2: parent 'rot' of joint 'mid' is not a joint of an earlier line" -- "$D" weights "$tube" --skeleton "$tmp/badskel.txt" --out "$tmp/no.glb"
printf '0 0\n' > "$tmp/badpts.txt"
expect weights-bad-handles 1 "expected 1..1024 rows of x y z" -- "$D" weights "$tube" --handles "$tmp/badpts.txt" --weights-out "$tmp/no.txt"
printf '0 0 0.5\n0 0 0.5001\n' > "$tmp/twopts.txt"
expect weights-two-on-one 1 "handles 0 and 1 are both nearest to vertex" -- "$D" weights "$tube" --handles "$tmp/twopts.txt" --weights-out "$tmp/no.txt"
check weights-no-output -- test ! -e "$tmp/no.glb" -a ! -e "$tmp/no.txt"

# deform bake: a manifest of a glTF job and a body job, the plan, shards
# equal to a serial run, resuming, and manifests refused before any work
bk="$tmp/bake"
mkdir -p "$bk"
cp "$rig" "$bk/rig.glb"
awk 'BEGIN { for (k = 0; k < 6; ++k) { for (j = 0; j < 72; ++j) printf "%g ", (j == 56 ? 0.1 * k : 0); printf "\n" } }' > "$bk/poses.txt"
cat > "$bk/m.json" <<'JSON'
{"version": 1, "chunk_frames": 2, "jobs": [
 {"name": "bend", "kind": "gltf", "asset": "rig.glb", "animation": "bend", "fps": 4, "frames": [0, 8],
  "method": "dqs", "output": "out/bend_{frame:02}.obj"},
 {"name": "body", "kind": "body", "asset": "synthetic", "poses": "poses.txt", "frames": [1, 5],
  "output": "out/body/{frame}.ply"}]}
JSON
expect bake-help 0 "usage: deform bake MANIFEST.json" -- "$D" bake --help
expect bake-list 0 "^7 body 5 1$" -- "$D" bake "$bk/m.json" --list
expect bake-check 0 "2 jobs, 8 chunks, 14 frames: all checked" -- "$D" bake "$bk/m.json" --check
check bake-check-writes-nothing -- test ! -e "$bk/out"
expect bake-serial 0 "8 chunks: 14 frames written \(0 redone\), 0 skipped" -- "$D" bake "$bk/m.json"
mv "$bk/out" "$bk/serial"
expect bake-shard0 0 "4 chunks: 7 frames written" -- "$D" bake "$bk/m.json" --shard 0/2
expect bake-shard1 0 "4 chunks: 7 frames written" -- "$D" bake "$bk/m.json" --shard 1/2
check bake-shards-equal-serial -- diff -r "$bk/serial" "$bk/out"
expect bake-again 0 "8 chunks: 0 frames written \(0 redone\), 14 skipped" -- "$D" bake "$bk/m.json"
printf 'x' >> "$bk/out/bend_03.obj"
rm "$bk/out/body/4.ply"
expect bake-resume 0 "8 chunks: 2 frames written \(1 redone\), 12 skipped" -- "$D" bake "$bk/m.json"
check bake-resume-equals-serial -- diff -r "$bk/serial" "$bk/out"
expect bake-one-chunk 0 "1 chunks: 0 frames written \(0 redone\), 2 skipped" -- "$D" bake "$bk/m.json" --chunk 3
expect bake-bad-chunk 2 "--chunk 8: the manifest has 8 chunks" -- "$D" bake "$bk/m.json" --chunk 8
expect bake-bad-shard 2 "--shard I" -- "$D" bake "$bk/m.json" --shard 2/2
sed 's/"frames": \[1, 5\]/"frames": [1, 6]/; s|out/|o2/|g' "$bk/m.json" > "$bk/o2.json"
expect bake-bad-range 1 "job 'body' \(manifest line 4\): frames \[1, 6\]: .*poses.txt has 6 frames \(0..5\)" -- "$D" bake "$bk/o2.json"
check bake-bad-range-nothing-written -- test ! -e "$bk/o2"
sed 's/"rig.glb"/"gone.glb"/; s|out/|o3/|g' "$bk/m.json" > "$bk/o3.json"
expect bake-missing-asset 1 "line 2: job 'bend' \(#0\): asset: .*gone.glb: No such file" -- "$D" bake "$bk/o3.json"
sed 's|"out/bend_|"../bend_|' "$bk/m.json" > "$bk/o4.json"
expect bake-outside 1 "job 'bend' \(#0\): output: '..' has a '..' component" -- "$D" bake "$bk/o4.json"
sed 's|"out/bend_|"rig.glb/bend_|' "$bk/m.json" > "$bk/o5.json"
expect bake-unwritable 1 "job 'bend' \(#0\): output: .*rig.glb is not a folder" -- "$D" bake "$bk/o5.json"
printf '{"version": 1, "jobs": [}' > "$bk/bad.json"
expect bake-bad-json 1 "bad.json: not valid JSON: line 1, column 25: expected a value" -- "$D" bake "$bk/bad.json"
check bake-bad-nothing-written -- test ! -e "$bk/o3" -a ! -e "$bk/bend_00.obj"

# deform fit-skin: bones and weights fitted to the demo's DQS bend, played
# back by deform skin at the error it reports; bad input
fs="$tmp/fitskin"
mkdir -p "$fs"
expect fit-skin-examples 0 "" -- "$D" skin "$rig" --method dqs --frames 0:11 --fps 6 --out "$fs/ex_%04d.obj" -q
expect fit-skin-help 0 "usage: deform fit-skin EXAMPLE" -- "$D" fit-skin --help
expect fit-skin 0 "12 examples, 5 bones \(0 unused\), 4 per vertex" -- "$D" fit-skin "$fs"/ex_*.obj --bones 5 --out "$fs/fit.glb" --weights-out "$fs/w.txt"
check fit-skin-rms-small -- test "$(sed -n 's/.*rms [0-9.e+-]* (\([0-9.e+-]*\) of the rest.*/\1/p' "$tmp/out" | awk '{ print ($1 < 5e-3) ? "ok" : $1 }')" = ok
expect fit-skin-gltf 0 "animations   1" -- "$D" info "$fs/fit.glb"
expect fit-skin-playback 0 "" -- "$D" skin "$fs/fit.glb" --anim fit --frames 7:7 --fps 30 --out "$fs/back.obj" -q
check fit-skin-playback-matches -- test "$(paste -d' ' "$fs/back.obj" "$fs/ex_0007.obj" | awk '$1 == "v" { n++; d = 0; for (k = 2; k <= 4; ++k) { x = $k - $(k + 4); d += x * x } s += d } END { print (n == 3120 && sqrt(s / n) < 0.01) ? "ok" : n " vertices, rms " sqrt(s / n) }')" = ok
check fit-skin-weights-rows -- test "$(grep -vc '^#' "$fs/w.txt")" -eq 3120
expect fit-skin-no-bones 2 "--bones is required" -- "$D" fit-skin "$fs/ex_0001.obj" --out "$fs/no1.glb"
expect fit-skin-not-gltf 2 "the skinned mesh is a .gltf or .glb" -- "$D" fit-skin "$fs/ex_0001.obj" --bones 2 --out "$fs/no2.obj"
expect fit-skin-mismatch 1 "has 7168 vertices, the rest mesh 3120: examples must correspond vertex by vertex" -- "$D" fit-skin "$fs/ex_0001.obj" "$tmp/body.obj" --bones 2 --out "$fs/no3.glb" --weights-out "$fs/no3.txt"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' > "$fs/tri.obj"
expect fit-skin-too-many-bones 1 "4 bones \(1..1024, at most the 3 vertices\)" -- "$D" fit-skin "$fs/tri.obj" --bones 4 --out "$fs/no4.glb"
check fit-skin-no-output -- test ! -e "$fs/no1.glb" -a ! -e "$fs/no2.obj" -a ! -e "$fs/no3.glb" -a ! -e "$fs/no3.txt" -a ! -e "$fs/no4.glb"

echo "cli: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
