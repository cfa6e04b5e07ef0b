#!/bin/sh
# make install into a temporary prefix, then build the README's C example
# against it with pkg-config (shared and static) and run it.
# Needs BUILD; prints "install: N passed, N failed".
set -u
tmp=$(mktemp -d /tmp/libdeform-install-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
pass=0
fail=0
ok() { echo "ok   $1"; pass=$((pass + 1)); }
bad() { echo "FAIL $1"; fail=$((fail + 1)); }
config=$(basename "$BUILD")

if make --no-print-directory install config="$config" PREFIX="$tmp/prefix" > "$tmp/install.log" 2>&1; then
  ok make-install
else
  bad make-install
  cat "$tmp/install.log"
fi
for f in include/deform.h lib/libdeform.a lib/libdeform.so lib/pkgconfig/libdeform.pc bin/deform; do
  if [ -e "$tmp/prefix/$f" ]; then ok "installed-$f"; else bad "installed-$f"; fi
done

# The README's example, verbatim, inside a harness that gives it a rig.
sed -n '/^```c$/,/^```$/p' README.md | sed '1d;$d' > "$tmp/snippet.c"
if [ ! -s "$tmp/snippet.c" ]; then
  bad readme-snippet-found
else
  ok readme-snippet-found
  {
    echo '#include <stdio.h>'
    echo '#include <stdint.h>'
    grep '^#include' "$tmp/snippet.c"
    cat << 'EOC'
int main(void) {
  enum { n = 3 };
  uint32_t joints = 2;
  float positions[n * 3] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  uint16_t joint_indices[n * 4] = {0, 1, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0};
  float weights[n * 4] = {1, 0, 0, 0, 0.5f, 0.5f, 0, 0, 1, 0, 0, 0};
  float posed[n * 3];
  /* joint 0 identity, joint 1 a translation by (0, 0, 2) */
  float joint_matrices[24] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 2};
EOC
    grep -v '^#include' "$tmp/snippet.c"
    cat << 'EOC'
  /* vertex 0: joint 0 -> (0,0,0); vertex 1: half-way -> (1,0,1); vertex 2: joint 1 -> (0,1,2) */
  const float want[n * 3] = {0, 0, 0, 1, 0, 1, 0, 1, 2};
  for (int i = 0; i < n * 3; ++i)
    if (posed[i] < want[i] - 1e-5f || posed[i] > want[i] + 1e-5f) {
      printf("posed[%d] = %g, want %g\n", i, posed[i], want[i]);
      return 1;
    }
  printf("readme example ok\n");
  return 0;
}
EOC
  } > "$tmp/example.c"
  export PKG_CONFIG_PATH="$tmp/prefix/lib/pkgconfig"
  if cc -std=c11 -Wall -Wextra -Werror -o "$tmp/example" "$tmp/example.c" $(pkg-config --cflags --libs libdeform) \
    > "$tmp/cc.log" 2>&1; then
    ok readme-example-builds-shared
    if LD_LIBRARY_PATH="$tmp/prefix/lib" DF_BACKEND=opencl "$tmp/example" | grep -q "readme example ok"; then
      ok readme-example-runs-opencl
    else
      bad readme-example-runs-opencl
    fi
    if LD_LIBRARY_PATH="$tmp/prefix/lib" DF_BACKEND=reference "$tmp/example" | grep -q "readme example ok"; then
      ok readme-example-runs-reference
    else
      bad readme-example-runs-reference
    fi
  else
    bad readme-example-builds-shared
    cat "$tmp/cc.log"
  fi
  if cc -std=c11 -o "$tmp/example_static" "$tmp/example.c" $(pkg-config --cflags libdeform) \
    "$tmp/prefix/lib/libdeform.a" $(pkg-config --libs-only-l --static libdeform | sed 's/-ldeform//') > "$tmp/cc2.log" 2>&1 &&
    "$tmp/example_static" | grep -q "readme example ok"; then
    ok readme-example-static
  else
    bad readme-example-static
    cat "$tmp/cc2.log"
  fi
fi
if "$tmp/prefix/bin/deform" version | grep -q "^libdeform "; then ok installed-deform-runs; else bad installed-deform-runs; fi

# pip install host/python into a venv (system site packages for numpy and
# cffi; no index, no build isolation: nothing is fetched), then the
# installed package finds the installed library through the loader and
# reads the header it was built with. From a copy: pip writes build/ and
# *.egg-info/ next to setup.py.
mkdir -p "$tmp/src/host"
cp -r host/python "$tmp/src/host/python"
cp host/deform.h "$tmp/src/host/deform.h"
rm -rf "$tmp/src/host/python/build" "$tmp/src/host/python/deform.egg-info"
if /usr/bin/python3 -m venv --system-site-packages "$tmp/venv" > "$tmp/venv.log" 2>&1 &&
  "$tmp/venv/bin/pip" install -q --no-index --no-build-isolation "$tmp/src/host/python" >> "$tmp/venv.log" 2>&1; then
  ok pip-install
  if (cd "$tmp" && env -u DF_LIBRARY LD_LIBRARY_PATH="$tmp/prefix/lib" "$tmp/venv/bin/python" -c '
import deform, deform._ffi as f, numpy as np
assert f.header_path().startswith(deform.__path__[0]), f.header_path()
with deform.Context(backend="reference") as ctx:
    s = deform.Skin(ctx, np.zeros((1, 3)), [[0]], [[1.0]], joint_count=1)
    m = np.eye(3, 4)
    m[:, 3] = [1, 2, 3]
    assert np.allclose(s.run([m]), [[1, 2, 3]])
print("pip package ok")' 2>&1 | grep -q "pip package ok"); then
    ok pip-package-runs
  else
    bad pip-package-runs
  fi
else
  bad pip-install
  cat "$tmp/venv.log"
fi

echo "install: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
