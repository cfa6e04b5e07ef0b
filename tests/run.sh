#!/bin/sh
# The test runner behind `make test`:  sh tests/run.sh BUILD_DIR...
# For each build directory (release, sanitize, ...): every test binary on
# PoCL, the kernel tests again under Oclgrind (small sizes, zero errors
# allowed), and the CLI tests. Prints one closing line
# "N passed, N failed, N skipped". A suite that runs no test (a filter that
# matches nothing) and a test binary that is missing both count as failed.
set -u
[ $# -ge 1 ] || { echo "usage: sh tests/run.sh BUILD_DIR..." >&2; exit 2; }
passed=0
failed=0
skipped=0
failures=""
# ASan must not insist on coming first when Oclgrind preloads its runtime.
# intercept_tls_get_addr=0: GCC 12's LeakSanitizer walks the dynamic TLS of
# the libraries the OpenCL loader dlopens (PoCL, LLVM) and, on the 2-vCPU
# AMD EPYC machine, met a bogus entry ("DTLS 10 at 0x892") and died with
# "Tracer caught signal 11" after every test had passed (test_gltf_cases,
# on this tree and the one before it); a sanitizer bug fixed upstream.
# Untracked, those blocks are no longer scanned as roots, which can only add
# leak reports (none in the 36 suites), never hide one; stacks and static
# TLS (libdeform's own, linked in) are still scanned.
export ASAN_OPTIONS="${ASAN_OPTIONS:-}${ASAN_OPTIONS:+:}verify_asan_link_order=0:intercept_tls_get_addr=0"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1}"
# Leaks inside PoCL's compiler threads are not ours (tests/lsan.supp).
export LSAN_OPTIONS="${LSAN_OPTIONS:-}${LSAN_OPTIONS:+:}suppressions=$(pwd)/tests/lsan.supp"

# Adds the counts of one cmocka run ($1: log file, $2: label, $3: exit status).
count_cmocka() {
  p=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) test(s)\./\1/p' "$1" | tail -n 1)
  f=$(sed -n 's/^\[  FAILED  \] \([0-9]*\) test(s), listed below:/\1/p' "$1" | tail -n 1)
  s=$(sed -n 's/^\[  SKIPPED \] \([0-9]*\) test(s), listed below:/\1/p' "$1" | tail -n 1)
  p=${p:-0}
  f=${f:-0}
  s=${s:-0}
  if [ "$3" -ne 0 ] && [ "$f" -eq 0 ]; then f=1; fi # crashed before its summary
  if [ $((p + f + s)) -eq 0 ]; then # a filter that matches nothing, or no tests at all
    f=1
    echo "---- $2 ran no test"
  fi
  passed=$((passed + p))
  failed=$((failed + f))
  skipped=$((skipped + s))
  if [ "$f" -ne 0 ]; then
    failures="$failures $2"
    echo "---- $2 failed (exit $3); log: $1"
    grep -E "ERROR|FAILED|error|Assertion|Sanitizer|DF_TEST_SEED" "$1" | head -n 40
  fi
  if [ "$s" -ne 0 ]; then grep "^\[  SKIPPED \] [a-z_]" "$1" | sed "s|^|     $2 |"; fi
  echo "$2: $p passed, $f failed, $s skipped"
}

# A test binary that should exist and does not (a build that silently
# dropped one) is a failure, not a suite that is never run.
missing_binary() {
  failed=$((failed + 1))
  failures="$failures $1"
  echo "---- $1: the test binary is missing"
}

# Runs a shell test script ($2) whose closing line is "$1: N passed, N failed".
run_script() {
  log="$logdir/$1.log"
  sh "$2" > "$log" 2>&1
  status=$?
  p=$(sed -n "s/^$1: \([0-9]*\) passed, \([0-9]*\) failed\$/\1/p" "$log")
  f=$(sed -n "s/^$1: \([0-9]*\) passed, \([0-9]*\) failed\$/\2/p" "$log")
  p=${p:-0}
  f=${f:-1}
  [ "$status" -ne 0 ] && [ "$f" -eq 0 ] && f=1
  passed=$((passed + p))
  failed=$((failed + f))
  if [ "$f" -ne 0 ]; then
    failures="$failures $tag/$1"
    grep "^FAIL" "$log"
  fi
  echo "$tag/$1: $p passed, $f failed"
}

# pytest over host/python/tests: its closing line "N passed, N failed,
# N skipped, N errors in Ts" counted like a cmocka summary.
run_pytest() {
  log="$logdir/pytest.log"
  DF_BUILD=$(pwd)/$BUILD DF_LIBRARY=$(pwd)/$BUILD/libdeform.so timeout 1200 \
    /usr/bin/python3 -m pytest -q -p no:cacheprovider host/python/tests > "$log" 2>&1
  status=$?
  last=$(grep -E "^(=+ )?[0-9]+ (passed|failed|skipped|error)" "$log" | tail -n 1)
  count() { echo "$last" | grep -oE "[0-9]+ $1" | grep -oE "^[0-9]+" || echo 0; }
  p=$(count passed); f=$(count failed); e=$(count error); s=$(count skipped)
  f=$((f + e))
  [ "$status" -ne 0 ] && [ "$f" -eq 0 ] && f=1
  [ $((p + f + s)) -eq 0 ] && f=1
  passed=$((passed + p)); failed=$((failed + f)); skipped=$((skipped + s))
  if [ "$f" -ne 0 ]; then
    failures="$failures $tag/pytest"
    grep -E "^(FAILED|ERROR)|Error" "$log" | head -n 40
  fi
  echo "$tag/pytest: $p passed, $f failed, $s skipped"
}

# The runner's own rules, checked on real cmocka output before anything
# relies on them: a filter that matches nothing must count as a failure, a
# skip as a skip, and a missing binary as a failure.
runner_self_test() {
  d=$(mktemp -d /tmp/libdeform-runner-XXXXXX)
  ok=1
  DF_TEST_FILTER=no_such_test CMOCKA_MESSAGE_OUTPUT=stdout "$1/tests/test_xform" > "$d/none.log" 2>&1
  r=$( (passed=0 failed=0 skipped=0 failures=""; count_cmocka "$d/none.log" x $? > /dev/null; echo "$passed $failed $skipped") )
  [ "$r" = "0 1 0" ] || { ok=0; echo "runner-self-test: a filter matching nothing counted '$r', not '0 1 0'"; }
  printf '[  PASSED  ] 2 test(s).\n[  SKIPPED ] 1 test(s), listed below:\n[  SKIPPED ] test_a\n' > "$d/skip.log"
  r=$( (passed=0 failed=0 skipped=0 failures=""; count_cmocka "$d/skip.log" x 0 > /dev/null; echo "$passed $failed $skipped") )
  [ "$r" = "2 0 1" ] || { ok=0; echo "runner-self-test: a skip counted '$r', not '2 0 1'"; }
  r=$( (passed=0 failed=0 skipped=0 failures=""; missing_binary x > /dev/null; echo "$passed $failed $skipped") )
  [ "$r" = "0 1 0" ] || { ok=0; echo "runner-self-test: a missing binary counted '$r', not '0 1 0'"; }
  rm -rf "$d"
  if [ "$ok" = 1 ]; then
    passed=$((passed + 1))
    echo "runner-self-test: 1 passed, 0 failed"
  else
    failed=$((failed + 1))
    failures="$failures runner-self-test"
  fi
}

run_build() {
BUILD=$1
export BUILD
tag=$(basename "$BUILD")
logdir="$BUILD/test-logs"
mkdir -p "$logdir"
for src in tests/test_*.c; do
  name=$(basename "$src" .c)
  [ "$name" = test_util ] && continue
  t="$BUILD/tests/$name"
  if [ ! -x "$t" ]; then
    missing_binary "$tag/$name"
    continue
  fi
  # a hang (e.g. a sanitizer deadlock at exit) fails the suite instead of stalling CI
  CMOCKA_MESSAGE_OUTPUT=stdout timeout 900 "$t" > "$logdir/$name.log" 2>&1
  count_cmocka "$logdir/$name.log" "$tag/$name" $?
done

# Oclgrind: the kernel tests on small sizes, with API checks, data-race and
# uninitialised-value detection. Any line in Oclgrind's log is a failure.
if command -v oclgrind > /dev/null 2>&1; then
  # First make sure the harness can fail: a kernel that writes one element
  # past its buffer must be reported.
  bad="$BUILD/test-logs/oob-kernels"
  rm -rf "$bad" && mkdir -p "$bad" && cp kernels/* "$bad/"
  sed -i 's/\.xyz, v, out_positions);/.xyz, v + 1u, out_positions);/' "$bad/skin_lbs.cl"
  grep -q "v + 1u, out_positions" "$bad/skin_lbs.cl" || echo "oclgrind-detects-oob: the sabotage no longer matches kernels/skin_lbs.cl"
  ASAN_OPTIONS="$ASAN_OPTIONS:detect_leaks=0" DF_KERNEL_DIR="$bad" oclgrind --log "$logdir/oclgrind-oob.log" "$BUILD/deform" demo --no-write --frames 2 --quiet > /dev/null 2>&1
  if grep -q "Invalid write" "$logdir/oclgrind-oob.log" 2> /dev/null; then
    passed=$((passed + 1))
    echo "oclgrind-detects-oob: 1 passed, 0 failed"
  else
    failed=$((failed + 1))
    failures="$failures $tag/oclgrind-detects-oob"
    echo "oclgrind-detects-oob: Oclgrind did not report a deliberate out-of-bounds write"
  fi
  # The runs below count only if OpenCL under oclgrind really is Oclgrind's device.
  if ! ASAN_OPTIONS="$ASAN_OPTIONS:detect_leaks=0" oclgrind "$BUILD/deform" devices 2>&1 | grep -q "Oclgrind Simulator"; then
    failed=$((failed + 1))
    failures="$failures $tag/oclgrind-device"
    echo "oclgrind-device: under oclgrind the selected device is not the Oclgrind simulator"
  fi
  # Two passes: every kernel with API and data-race checks, then with the
  # uninitialised-value checker too, minus DQS, on which Oclgrind 21.10's
  # checker itself segfaults (docs/architecture.md, "Testing").
  # test_solve runs one test per process in the uninit pass: each is clean
  # alone, but after another solver was created and released in the same
  # process Oclgrind flags its fresh buffers (docs/architecture.md).
  # test_arap: its kernels, the rotation kernel and one global step (the
  # iteration tests would take hours in the simulator); not in the uninit
  # pass, whose checker segfaults on the ARAP kernels as on DQS. The fused
  # rig kernel (test_rig, test_body, test_psd) likewise runs the full pass
  # only: the uninit checker dies silently on it, as on the centers-of-
  # rotation kernels (test_cor), whose runtime kernel is DQS's shape.
  # Delta mush (test_dmush) likewise: under the uninit checker the
  # smoothing's csr_spmv3 stores are reported uninitialised although its
  # input is dm_pack's fully written rows (docs/reliability.md); on direct
  # delta mush's kernel (its SVD is ARAP's) the checker dies silently.
  # Fit-skin's double kernels (test_fitskin's device test, 6 iterations
  # under DF_TEST_SMALL: 10 s) likewise run the full pass only: the uninit
  # checker exits with 255 at their first launch.
  # test_solve's test_host_threads (bit-identical answers for 1, 2 and 5
  # host threads) runs everywhere but here: its kernels are the other
  # tests', and under the simulator it cost 150 s (release) and about 300 s
  # (ASan) of CI.
  for run in "test_skin:full" "test_cl:full" "test_validation:full" "test_sparse:full" \
    "test_solve:full:test_cg_*" "test_solve:full:test_jacobi" "test_solve:full:test_not_converged" \
    "test_solve:full:test_warm_start_cache" "test_solve:full:test_solve_b4" "test_solve:full:test_amg" \
    "test_arap:full:test_kernels_*" "test_arap:full:test_rotation_vs_lapack" "test_arap:full:test_global_vs_lapack" \
    "test_rbf:full:test_kernel_vs_reference" "test_rbf:uninit:test_kernel_vs_reference" \
    "test_blendshape:full" \
    "test_rig:full:test_fused_vs_reference_and_unfused" "test_body:full:test_batch_vs_reference" \
    "test_psd:full:test_examples_exact" \
    "test_mls:full:test_kernel_vs_reference" "test_mls:uninit:test_kernel_vs_reference" \
    "test_ffd:full:test_kernel_vs_reference" "test_cage:full:test_kernels_vs_reference" \
    "test_cage:full:test_green" "test_cage:full:test_truncation" \
    "test_weights:full:test_distance_kernel_vs_reference" "test_fitskin:full:test_device_matches_reference" \
    "test_cor:full:test_centers_kernel_vs_reference" "test_cor:full:test_runtime_kernel_vs_reference" \
    "test_dmush:full:test_kernel_vs_reference" "test_dmush:full:test_rest_and_rigid" \
    "test_dmush:full:test_ddm_kernel_vs_reference" \
    "test_skin:uninit" "test_cl:uninit" "test_validation:uninit" "test_sparse:uninit" \
    "test_solve:uninit:test_cg_matches_direct" "test_solve:uninit:test_cg_large" "test_solve:uninit:test_jacobi" \
    "test_solve:uninit:test_not_converged" "test_solve:uninit:test_amg" "test_solve:uninit:test_cg_one_rhs" \
    "test_solve:uninit:test_cg_iterates" "test_solve:uninit:test_warm_start_cache"; do
    t=${run%%:*}
    pass=${run#*:}
    filter=""
    case "$pass" in
      uninit:*) filter=${pass#uninit:}; pass=uninit-$filter ;;
      full:*) filter=${pass#full:}; pass=full-$(echo "$filter" | tr -d '*') ;;
    esac
    if [ ! -x "$BUILD/tests/$t" ]; then
      missing_binary "$tag/oclgrind-$t-$pass"
      continue
    fi
    log="$logdir/oclgrind-$t-$pass.log"
    rm -f "$log"
    case "$pass" in uninit*) pass_uninit=1 ;; *) pass_uninit=0 ;; esac
    if [ "$pass_uninit" = 1 ]; then
      extra="--uninitialized"
      nodqs=1
    else
      extra=""
      nodqs=0
    fi
    ASAN_OPTIONS="$ASAN_OPTIONS:detect_leaks=0" DF_TEST_SMALL=1 DF_TEST_NO_DQS=$nodqs DF_TEST_FILTER=$filter CMOCKA_MESSAGE_OUTPUT=stdout \
      timeout 900 oclgrind --log "$log" --check-api --data-races $extra "$BUILD/tests/$t" > "$logdir/oclgrind-$t-$pass.out" 2>&1
    status=$?
    if [ -s "$log" ]; then
      echo "---- Oclgrind ($pass) reported errors for $t:"
      head -n 40 "$log"
      status=1
      echo "[  FAILED  ] 1 test(s), listed below:" >> "$logdir/oclgrind-$t-$pass.out"
    fi
    count_cmocka "$logdir/oclgrind-$t-$pass.out" "$tag/oclgrind-$t-$pass" $status
  done
else
  failed=$((failed + 1))
  failures="$failures $tag/oclgrind-missing"
  echo "oclgrind is not installed (make deps installs it)"
fi

# The RBF kernel test must catch a thin-plate kernel that is off by a
# factor of 2 in the tiled (GPU-shape) kernel: its old tolerance did not.
if [ "$tag" = release ]; then
  bad="$BUILD/test-logs/tps-kernels"
  rm -rf "$bad" && mkdir -p "$bad" && cp kernels/* "$bad/"
  sed -i 's/  return 0\.5f \* p \* log(r2);/  return 1.0f * p * log(r2);/' "$bad/rbf.cl"
  if ! grep -q "return 1.0f \* p \* log(r2);" "$bad/rbf.cl"; then
    failed=$((failed + 1)); failures="$failures rbf-detects-tps-x2"
    echo "rbf-detects-tps-x2: the sabotage no longer matches kernels/rbf.cl"
  elif DF_KERNEL_DIR="$bad" DF_TEST_FILTER=test_kernel_vs_reference CMOCKA_MESSAGE_OUTPUT=stdout \
      "$BUILD/tests/test_rbf" > "$logdir/rbf-sabotage.log" 2>&1; then
    failed=$((failed + 1)); failures="$failures rbf-detects-tps-x2"
    echo "rbf-detects-tps-x2: test_rbf passed with a thin-plate kernel off by 2x"
  else
    passed=$((passed + 1))
    echo "rbf-detects-tps-x2: 1 passed, 0 failed"
  fi
fi

# The house's layering (tests/layering.sh): include arrows between the
# wings, an OpenCL-free reference, no raw OpenCL outside cl/. Source-level:
# once, with the release build.
[ "$tag" = release ] && run_script layering tests/layering.sh

# CLI tests, and the malformed-input corpus (every kind of file the command
# reads, each refused with its own message, nothing written).
run_script cli tests/cli.sh
run_script corpus tests/corpus.sh

# Installing and building the README example against the install (release
# only: the sanitize library needs the sanitizer runtimes at link time).
[ "$tag" = release ] && run_script install tests/install.sh

# The Python package (host/python/) and the Dask bake driver, with pytest
# over this build's libdeform.so (release only: an ASan library cannot be
# dlopen'ed into an uninstrumented python). Debian's python3, which has
# the packages .ci/deps installs.
[ "$tag" = release ] && run_pytest

}

runner_self_test "$1"
for b in "$@"; do
  echo "== $b"
  run_build "$b"
done

# ThreadSanitizer (make test builds build/tsan): two contexts in two
# threads, mesh I/O from several threads, and the host's worker threads
# (df_parallel_blocks) in the solvers' host passes, direct delta mush's
# precompute, the skinning decomposition, the heat method's fields and
# the weights' direct solves (their handle groups on the threads).
# Any report fails the run.
if [ -n "${TSAN_BUILD:-}" ]; then
  echo "== $TSAN_BUILD"
  mkdir -p "$TSAN_BUILD/test-logs"
  for run in "test_threads:" "test_meshfile:test_threads" "test_solve:test_host_threads" "test_dmush:test_ddm_threads" \
             "test_fitskin:test_threads_do_not_change_it" "test_geodesic:test_fields" "test_weights:test_bbw"; do
    t=${run%%:*}
    filter=${run#*:}
    log="$TSAN_BUILD/test-logs/$t.log"
    if [ ! -x "$TSAN_BUILD/tests/$t" ]; then
      missing_binary "tsan/$t"
      continue
    fi
    TSAN_OPTIONS="${TSAN_OPTIONS:-}${TSAN_OPTIONS:+:}halt_on_error=1:exitcode=66" DF_TEST_FILTER=$filter \
      CMOCKA_MESSAGE_OUTPUT=stdout timeout 900 "$TSAN_BUILD/tests/$t" > "$log" 2>&1
    status=$?
    if grep -q "WARNING: ThreadSanitizer" "$log"; then
      grep -A 20 "WARNING: ThreadSanitizer" "$log" | head -n 40
      status=1
      echo "[  FAILED  ] 1 test(s), listed below:" >> "$log"
    fi
    count_cmocka "$log" "tsan/$t" $status
  done
fi

[ -n "$failures" ] && echo "failed:$failures"
echo "$passed passed, $failed failed, $skipped skipped"
[ "$failed" -eq 0 ]
