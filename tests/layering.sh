#!/bin/sh
# The house's layering (docs/architecture.md, "Wings and arrows"), held:
#  1. every #include "..." in host/ and cl/ follows an allowed arrow
#     between wings;
#  2. `cc -M` of every host/ref/ file lists no OpenCL header and no
#     libdeform header outside host/ref/;
#  3. no raw kernel / program / argument / enqueue call outside cl/.
# Prints "N passed, N failed"; exit 1 on any failure.
set -u
cd "$(dirname "$0")/.."
CC=${CC:-cc}
pass=0 fail=0
bad() { fail=$((fail + 1)); echo "FAIL: $*"; }

# allowed WING: the wings it may include (besides itself). "api" is
# host/deform.h, the public header.
allowed() {
  case $1 in
    ref|cl|io|api) echo "" ;;
    core)    echo "api cl" ;;
    mesh)    echo "api core io ref" ;;
    solve)   echo "api core cl ref" ;;
    skin)    echo "api core cl ref" ;;
    gltf)    echo "api core io ref skin" ;;
    edit)    echo "api core cl ref mesh solve" ;;
    example) echo "api core cl ref skin solve gltf" ;;
    space)   echo "api core cl ref mesh solve" ;;
    weights) echo "api core cl ref mesh solve" ;;
    bake)    echo "api core" ;;
    support) echo "api core gltf" ;;
    cli)     echo "api support core cl" ;;
    *)       echo "?" ;;
  esac
}
wing_of() {
  case $1 in
    host/deform.h) echo api ;;
    cl/*) echo cl ;;
    host/*/*) p=${1#host/}; echo "${p%%/*}" ;;
    *) echo other ;;
  esac
}

files=$(find host cl -name '*.c' -o -name '*.h' -o -name '*.cpp' | sort)
for f in $files; do
  from=$(wing_of "$f")
  ok=1
  for inc in $(sed -n 's/^[[:space:]]*#[[:space:]]*include[[:space:]]*"\([^"]*\)".*/\1/p' "$f"); do
    dir=$(dirname "$f")
    if [ -e "$dir/$inc" ]; then t=$dir/$inc
    elif [ -e "host/$inc" ]; then t=host/$inc
    elif [ -e "cl/$inc" ]; then t=cl/$inc
    else bad "$f includes \"$inc\", which is in no wing"; ok=0; continue; fi
    t=$(realpath --relative-to=. "$t")
    to=$(wing_of "$t")
    [ "$to" = "$from" ] && continue
    case " $(allowed "$from") " in
      *" $to "*) ;;
      *) bad "$f ($from) includes $t ($to): not an allowed arrow"; ok=0 ;;
    esac
  done
  if [ "$from" != cl ] && grep -q '#[[:space:]]*include[[:space:]]*<CL/' "$f"; then
    bad "$f includes an OpenCL header directly (only cl/ may)"; ok=0
  fi
  [ $ok -eq 1 ] && pass=$((pass + 1))
done

for f in host/ref/*.c; do
  deps=$($CC -std=c11 -D_DEFAULT_SOURCE -M "$f" 2>&1) || { bad "$CC -M $f: $deps"; continue; }
  leak=$(printf '%s\n' "$deps" | tr ' \\' '\n\n' | grep -E 'CL/|dfcl\.h|host/[a-z]+/' | grep -v 'host/ref/' | head -3)
  if [ -n "$leak" ]; then bad "$f reaches $(echo $leak)"; else pass=$((pass + 1)); fi
done

raw='\bcl(CreateKernel|SetKernelArg|EnqueueNDRangeKernel|CreateProgramWith[A-Za-z]*|BuildProgram)[[:space:]]*\('
hits=$(grep -rnE "$raw" host perf --include='*.c' --include='*.h' --include='*.cpp' | grep -v '^cl/')
if [ -n "$hits" ]; then bad "raw OpenCL calls outside cl/:"; echo "$hits" | head -20
else pass=$((pass + 1)); fi

# 4. the API grammar's return rule (host/deform.h's opening comment): every
#    function returns df_status but the destroy / free functions and the
#    listed string getters.
getters=" df_status_string df_last_error df_context_device_name df_gltf_warning df_gltf_target_name df_arkit_name "
header=${API_HEADER:-host/deform.h}
decls=$(grep -v '^[[:space:]]*#' "$header" | tr '\n' ' ' | sed 's|/\*[^*]*\*\+\([^/*][^*]*\*\+\)*/||g' | tr ';' '\n' |
        sed -n 's/^[[:space:]]*\(\(const \)\?[a-z_]\+[[:space:]*]*\)\(df_[a-z0-9_]*\)[[:space:]]*(.*/\1|\3/p')
echo "$decls" | while IFS='|' read -r ret name; do
  ret=$(echo "$ret" | tr -s ' ' | sed 's/ *$//')
  case "$ret" in
    df_status) ;;
    void) case "$name" in *_destroy|*_free) ;; *) echo "FAIL: $name returns void (not a destroy/free)";; esac ;;
    "const char *"|"const char*") case "$getters" in *" $name "*) ;; *) echo "FAIL: $name returns a string but is not a listed getter";; esac ;;
    *) echo "FAIL: $name returns '$ret'" ;;
  esac
done > build/api-returns.txt 2>&1 || true
n_decl=$(echo "$decls" | grep -c '|')
if [ "$n_decl" -lt 100 ]; then bad "only $n_decl declarations found in host/deform.h: the scan is broken"
elif [ -s build/api-returns.txt ]; then fail=$((fail + 1)); cat build/api-returns.txt
else pass=$((pass + 1)); fi

echo "layering: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
