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
check demo-no-temp-files -- test -z "$(ls "$tmp/demo" | grep '\.tmp$')"
check demo-obj-content -- test "$(grep -c '^v ' "$tmp/demo/demo_lbs_0001.obj")" -eq 3120 -a "$(grep -c '^f ' "$tmp/demo/demo_lbs_0001.obj")" -eq 6144
expect demo-report 0 "DQS mean 0\.2500 \(100\.0% of rest\)" -- "$D" demo --no-write --frames 2
expect demo-unwritable-dir 1 "cannot create" -- "$D" demo --out /proc/libdeform-no-such-dir --frames 2
expect demo-reference 0 "device +reference \(CPU, double\)" -- env DF_BACKEND=reference "$D" demo --no-write --frames 2
expect demo-bad-env-backend 1 "DF_BACKEND='bogus'" -- env DF_BACKEND=bogus "$D" demo --no-write --frames 2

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

# The benchmark still runs (tiny sizes; its numbers are not checked).
expect bench-smoke 0 "lbs +opencl +1000 +4" -- "$BUILD/perf/bench_skin" --sizes 1000 --influences 4 --reps 2 --csv "$tmp/bench.csv"
check bench-csv -- test "$(head -n 1 "$tmp/bench.csv" | cut -d, -f1-4)" = "method,backend,vertices,influences"
expect bench-bad-args 2 "usage: bench_skin" -- "$BUILD/perf/bench_skin" --bogus

echo "cli: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
