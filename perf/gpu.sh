#!/bin/sh
# perf/gpu.sh (issue 13): the kernel suites and the sweep on a GPU.
#
#   sh perf/gpu.sh [--device SPEC] [--allow-cpu] [--quick]
#
# On a machine with an NVIDIA or AMD OpenCL device: installs the missing
# Debian packages (.ci/deps; offline, it goes on with what is installed),
# builds, runs every cmocka suite (each kernel against the reference) on
# that device, runs the sweep there, and prints out/perf/summary.csv and
# the two GPU targets: LBS 1M x 4 at >= 60% of the device's own copy
# bandwidth, and a CG iteration at 1M within 2x of its floor (its bytes
# over that bandwidth). Everything is written under out/gpu/ and
# out/perf/; the whole run is meant to fit in 10 minutes.
#
# --device SPEC  a DF_DEVICE value ("P:D" or a name substring); default the
#                first GPU or accelerator that `deform devices` lists.
# --allow-cpu    run on the CPU device when there is no GPU (a dry run of
#                this script on PoCL; the targets then say nothing).
# --quick        the sweep's small sizes (perf/sweep.sh --quick).
set -u
cd "$(dirname "$0")/.."
t0=$(date +%s)
step() { echo "== $* ($(($(date +%s) - t0)) s)"; }
dev="" allow_cpu=0 quick=""
while [ $# -gt 0 ]; do
  case "$1" in
    --device) dev=${2:?--device needs a value}; shift ;;
    --allow-cpu) allow_cpu=1 ;;
    --quick) quick=--quick ;;
    *) echo "usage: sh perf/gpu.sh [--device SPEC] [--allow-cpu] [--quick]" >&2; exit 2 ;;
  esac
  shift
done
B=build/release
out=out/gpu
mkdir -p "$out" out/perf

step set-up
sh .ci/deps || echo "gpu.sh: the Debian set-up did not complete (offline?); going on with what is installed"
sh .ci/deps perf > /dev/null 2>&1 || echo "gpu.sh: the peers' packages are not all installed; their rows stay empty"

step build
jobs=$(nproc 2> /dev/null || echo 2)
if ! make -j"$jobs" all > "$out/build.log" 2>&1; then
  tail -n 30 "$out/build.log"
  echo "gpu.sh: the build failed (log: $out/build.log)"
  exit 1
fi
[ -f /usr/include/viennacl/compressed_matrix.hpp ] && make -s "$B/perf/peer_viennacl" > /dev/null 2>&1

step device
"$B/deform" devices | tee "$out/devices.txt"
if [ -z "$dev" ]; then
  # "* P:D  TYPE  name ..." or "  P:D  TYPE  name ...": the first GPU / accelerator
  dev=$(sed -n 's/^[* ] *\([0-9][0-9]*:[0-9][0-9]*\)  *\(GPU\|ACCELERATOR\) .*/\1/p' "$out/devices.txt" | head -n 1)
fi
if [ -z "$dev" ]; then
  if [ "$allow_cpu" = 1 ]; then
    dev=$(sed -n 's/^[* ] *\([0-9][0-9]*:[0-9][0-9]*\)  *CPU .*/\1/p' "$out/devices.txt" | head -n 1)
    echo "gpu.sh: no GPU; --allow-cpu: running on the CPU device $dev (the GPU targets say nothing here)"
  else
    echo "gpu.sh: no GPU OpenCL device is visible. Install the vendor's ICD: NVIDIA, the driver's OpenCL"
    echo "  (Debian: nvidia-opencl-icd from non-free, with the matching nvidia-driver); AMD, mesa-opencl-icd or"
    echo "  ROCm's rocm-opencl-runtime. Then check: clinfo -l"
    exit 3
  fi
fi
[ -n "$dev" ] || { echo "gpu.sh: no OpenCL device at all"; exit 3; }
export DF_DEVICE="$dev"
echo "DF_DEVICE=$DF_DEVICE: $("$B/deform" devices --device "$dev" | sed -n 's/^\* *//p')"

step "kernel suites on $dev"
# every cmocka suite, each kernel against the reference; in parallel, since
# most of their time is the reference on the host's cores
ls "$B"/tests/test_* | grep -v '\.d$' > "$out/suites.txt"
xargs -P "$jobs" -I{} sh -c 'CMOCKA_MESSAGE_OUTPUT=stdout timeout 300 "$1" > "$2/$(basename "$1").log" 2>&1; echo "$? $1"' \
  _ {} "$out" < "$out/suites.txt" > "$out/suites.rc"
passed=0 failed=0 skipped=0 bad=""
while read -r rc t; do
  log="$out/$(basename "$t").log"
  p=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) test.*/\1/p' "$log" | tail -n 1)
  f=$(sed -n 's/^\[  FAILED  \] \([0-9]*\) test.*/\1/p' "$log" | tail -n 1)
  s=$(sed -n 's/^\[  SKIPPED \] \([0-9]*\) test.*/\1/p' "$log" | tail -n 1)
  p=${p:-0} f=${f:-0} s=${s:-0}
  [ "$rc" -ne 0 ] && [ "$f" -eq 0 ] && f=1
  [ $((p + f + s)) -eq 0 ] && f=1
  passed=$((passed + p)) failed=$((failed + f)) skipped=$((skipped + s))
  [ "$f" -ne 0 ] && bad="$bad $(basename "$t")"
done < "$out/suites.rc"
echo "suites on $dev: $passed passed, $failed failed, $skipped skipped${bad:+ (failed:$bad; logs in $out/)}"

step "sweep on $dev"
BUILD=$B sh perf/sweep.sh $quick > "$out/sweep.log" 2>&1 || { tail -n 20 "$out/sweep.log"; echo "gpu.sh: the sweep failed"; }
n1m=1000000
[ -n "$quick" ] && n1m=100000
if [ -z "$quick" ]; then
  step "CG at 1M on $dev"
  "$B/perf/bench_solve" --sizes 1000000 --gap-max 0 --step-runs 0 --csv "$out/solve_1m.csv" > "$out/solve_1m.txt" 2>&1 ||
    echo "gpu.sh: bench_solve at 1M failed (see $out/solve_1m.txt)"
fi

step summary
cat out/perf/summary.csv 2> /dev/null || echo "gpu.sh: no out/perf/summary.csv"
# The GPU targets from the CSVs: the device's copy bandwidth is measured by
# bench_skin in the same run (device_copy_gbps).
/usr/bin/python3 - "$n1m" "$out" << 'EOF'
import csv, os, sys
n, out = sys.argv[1], sys.argv[2]
def rows(p):
    return list(csv.DictReader(open(p))) if os.path.exists(p) else []
skin = [r for r in rows("out/perf/skin.csv") if r["method"] == "lbs" and r["backend"] == "opencl"
        and r["vertices"] == n and r["influences"] == "4"]
if skin and skin[0].get("device_copy_gbps"):
    r = skin[0]
    frac = float(r["fraction_of_copy"])
    print("LBS %s x 4: %.1f GB/s, device copy %.1f GB/s: %.0f%% (target >= 60%%: %s)"
          % (n, float(r["gbps"]), float(r["device_copy_gbps"]), 100 * frac, "reached" if frac >= 0.6 else "not reached"))
    copy = float(r["device_copy_gbps"])
    cg = rows(os.path.join(out, "solve_1m.csv"))
    if cg and copy > 0:
        g = float(cg[0]["cg_gbps"])
        print("CG iteration at 1M: %.3f ms, %.1f GB/s: %.2fx its floor at the device copy (target <= 2x: %s)"
              % (float(cg[0]["cg_iter_ms"]), g, copy / g, "reached" if copy / g <= 2 else "not reached"))
else:
    print("no LBS %s x 4 row with the device's copy bandwidth in out/perf/skin.csv" % n)
EOF
echo "gpu.sh: $(($(date +%s) - t0)) s"
[ "$failed" -eq 0 ]
