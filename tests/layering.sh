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

echo "layering: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
