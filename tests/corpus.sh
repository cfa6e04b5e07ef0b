#!/bin/sh
# The malformed-input corpus (docs/reliability.md): generates bad files of
# every kind the command reads (glTF / GLB, OBJ / PLY / OFF / STL, handles,
# point tables, lattices, cages, .tet, .dfbody), runs the command that reads each, and
# checks the documented exit status, the specific message, and that no
# output file (and no temporary) was left. Needs BUILD. Closing line:
# "corpus: N passed, N failed". run.sh runs it on every build (ASan/UBSan
# included).
set -u
D="$BUILD/deform"
export ASAN_OPTIONS="${ASAN_OPTIONS:-}${ASAN_OPTIONS:+:}detect_leaks=0"
export DF_BACKEND=reference # the parsers are the subject; no kernel builds
t=$(mktemp -d /tmp/libdeform-corpus-XXXXXX)
trap 'rm -rf "$t"' EXIT
pass=0
fail=0
n=0

# bad NAME STATUS PATTERN -- command...: the command must exit STATUS with
# PATTERN (extended regex) in its output, and write nothing into $t/out/.
bad() {
  name=$1 want=$2 pattern=$3
  shift 4
  n=$((n + 1))
  rm -rf "$t/out" && mkdir -p "$t/out"
  timeout 120 "$@" > "$t/log" 2>&1
  got=$?
  left=$(ls -A "$t/out")
  if [ "$got" -ne "$want" ] || ! grep -Eq -e "$pattern" "$t/log" || [ -n "$left" ]; then
    echo "FAIL $name: exit $got (want $want)${left:+, left behind: $left}"
    sed 's/^/    /' "$t/log" | head -n 8
    fail=$((fail + 1))
  else
    pass=$((pass + 1))
    [ -n "${CORPUS_SHOW:-}" ] && echo "ok   $name: $(head -n 1 "$t/log" | cut -c1-220)"
  fi
}

# ---------------------------------------------------------------- glTF
# One triangle with a skin; $1 replaces the accessors, $2 the bufferViews,
# $3 is appended to the top level, $4 replaces the nodes.
z96=$(head -c 96 /dev/zero | base64 -w0)
gltf() {
  acc=${1:-'{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}'}
  views=${2:-'{"buffer":0,"byteLength":36}'}
  nodes=${4:-'{"mesh":0}'}
  printf '{"asset":{"version":"2.0"}%s,"scenes":[{"nodes":[0]}],"nodes":[%s],' "${3:-}" "$nodes"
  printf '"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"accessors":[%s],"bufferViews":[%s],' "$acc" "$views"
  printf '"buffers":[{"byteLength":96,"uri":"data:application/octet-stream;base64,%s"}]}\n' "$z96"
}
g() { # g NAME STATUS PATTERN ACCESSORS VIEWS EXTRA NODES
  gltf "${4:-}" "${5:-}" "${6:-}" "${7:-}" > "$t/$1.gltf"
  bad "gltf-$1" "$2" "$3" -- "$D" skin "$t/$1.gltf" --out "$t/out/x.obj"
}
V3='"componentType":5126,"type":"VEC3"'
g count-past-view 1 "exceeds bufferView 0 length 36" "{\"bufferView\":0,\"count\":4,$V3}"
g view-past-buffer 1 "exceeds buffer 0 length 96" "" '{"buffer":0,"byteOffset":80,"byteLength":36}'
g view-missing 1 "POSITION: bufferView 5 does not exist \\(the file has 1\\)" "{\"bufferView\":5,\"count\":3,$V3}"
g buffer-missing 1 "bufferView 0: buffer 3 does not exist \\(the file has 1\\)" "" '{"buffer":3,"byteLength":36}'
g count-zero 1 "POSITION\\): count is 0" "{\"bufferView\":0,\"count\":0,$V3}"
g count-overflow 1 "overflows" "{\"bufferView\":0,\"count\":2305843009213693952,$V3}"
g offset-overflow 1 "byteOffset 18446744073709551600 \\+ stride 12 \\* \\(count 3 - 1\\) overflows" "{\"bufferView\":0,\"byteOffset\":18446744073709551600,\"count\":3,$V3}"
g stride-small 1 "byteStride 4 is smaller than its element" "" '{"buffer":0,"byteLength":36,"byteStride":4}'
g int-component 1 "componentType 5124 is not a glTF 2.0 type" '{"bufferView":0,"componentType":5124,"count":3,"type":"VEC3"}'
g bad-component 1 "Invalid .componentType. in accessor. Got 9999" '{"bufferView":0,"componentType":9999,"count":3,"type":"VEC3"}'
g vec2-position 1 "type has 2 components.*expected 3" '{"bufferView":0,"componentType":5126,"count":3,"type":"VEC2"}'
g matrix-position 1 "expected 3" '{"bufferView":0,"componentType":5126,"count":1,"type":"MAT3"}'
g unknown-type 1 "Unsupported .type. for accessor object. Got \"VEC7\"" '{"bufferView":0,"componentType":5126,"count":3,"type":"VEC7"}'
g bomb-no-view 1 "250000000 elements without a bufferView" "{\"count\":250000000,$V3}"
g bomb-sparse 1 "90000000 elements without a bufferView, more than the 1 " "{\"count\":90000000,$V3,\"sparse\":{\"count\":1,\"indices\":{\"bufferView\":0,\"componentType\":5125},\"values\":{\"bufferView\":0}}}"
g sparse-decreasing 1 "sparse index 1 = 0 \\(indices must increase" "{\"bufferView\":0,\"count\":3,$V3,\"sparse\":{\"count\":2,\"indices\":{\"bufferView\":1,\"componentType\":5125},\"values\":{\"bufferView\":0}}}" '{"buffer":0,"byteLength":36},{"buffer":0,"byteOffset":40,"byteLength":8}'
g sparse-count-big 1 "sparse count 5 must be 1..count 3" "{\"bufferView\":0,\"count\":3,$V3,\"sparse\":{\"count\":5,\"indices\":{\"bufferView\":0,\"componentType\":5125},\"values\":{\"bufferView\":0}}}"
g sparse-signed 1 "sparse indices componentType 5122 \\(need unsigned\\)" "{\"bufferView\":0,\"count\":3,$V3,\"sparse\":{\"count\":1,\"indices\":{\"bufferView\":0,\"componentType\":5122},\"values\":{\"bufferView\":0}}}"
g node-self-child 1 "node 0: is its own child" "" "" "" '{"mesh":0,"children":[0]}'
g node-cycle 1 "cycle" "" "" "" '{"mesh":0,"children":[1]},{"children":[0]}'
g node-two-parents 1 "node 2: has two parents \\(nodes 0 and 1\\)" "" "" "" '{"mesh":0,"children":[2]},{"children":[2]},{}'
g node-missing-child 1 "node 0: child 7 does not exist \\(the file has 1 nodes\\)" "" "" "" '{"mesh":0,"children":[7]}'
g node-huge-translation 1 "not finite in float" "" "" "" '{"mesh":0,"translation":[1e300,0,0]}'
g node-matrix-short 1 "node 0: matrix has 3 numbers, expected 16" "" "" "" '{"mesh":0,"matrix":[1,0,0]}'
g mesh-missing 1 "node 0: mesh 4 does not exist \\(the file has 1\\)" "" "" "" '{"mesh":4}'
g skin-missing 1 "node 0: skin 2 does not exist \\(the file has 0\\)" "" "" "" '{"mesh":0,"skin":2}'
g required-draco 1 "extension 'KHR_draco_mesh_compression' is required" "" "" ',"extensionsUsed":["KHR_draco_mesh_compression"],"extensionsRequired":["KHR_draco_mesh_compression"]'
g required-meshopt 1 "extension 'EXT_meshopt_compression' is required" "" "" ',"extensionsUsed":["EXT_meshopt_compression"],"extensionsRequired":["EXT_meshopt_compression"]'
g skin-joint-missing 1 "skin 0: joint 0 is node 9, which does not exist" "" "" ',"skins":[{"joints":[9]}]'
g anim-sampler-missing 1 "animation 0 channel 0: sampler 3 does not exist \\(it has 0\\)" "" "" ',"animations":[{"samplers":[],"channels":[{"sampler":3,"target":{"node":0,"path":"translation"}}]}]'
g anim-input-missing 1 "animation 0 sampler 0 input: accessor 8 does not exist \\(the file has 1\\)" "" "" ',"animations":[{"samplers":[{"input":8,"output":0}],"channels":[{"sampler":0,"target":{"node":0,"path":"translation"}}]}]'
g anim-input-vec3 1 "\\(animation 0 sampler 0 input\\): type has 3 components, expected 1" "" "" ',"animations":[{"samplers":[{"input":0,"output":0}],"channels":[{"sampler":0,"target":{"node":0,"path":"translation"}}]}]'
g scene-missing 1 "scene 5 does not exist \\(the file has 1\\)" "" "" ',"scene":5'
# the JSON itself
gltf > "$t/ok.gltf"
for cut in 10 40 120 300; do
  head -c $cut "$t/ok.gltf" > "$t/cut$cut.gltf"
  bad "gltf-json-cut-$cut" 1 "parse error at line 1, column $((cut + 1))" -- "$D" skin "$t/cut$cut.gltf" --out "$t/out/x.obj"
done
printf '{"asset":{"version":"2.0"},"extras":' > "$t/deep.gltf"
awk 'BEGIN { for (i = 0; i < 20000; ++i) printf "["; for (i = 0; i < 20000; ++i) printf "]"; print "}" }' >> "$t/deep.gltf"
bad gltf-json-deep 1 "nests deeper than 128" -- "$D" info "$t/deep.gltf"
printf '\357\273\277  \n' > "$t/bom.gltf"
bad gltf-only-bom 1 "empty" -- "$D" info "$t/bom.gltf"
printf 'hello world' > "$t/text.gltf"
bad gltf-not-json 1 "not a glTF file: it starts with bytes 68 65 6c 6c" -- "$D" info "$t/text.gltf"
# buffer uris that leave the folder
mkdir -p "$t/asset"
head -c 36 /dev/zero > "$t/secret.bin"
u=0
for uri in "../secret.bin" "%2e%2e/secret.bin" "sub/../../secret.bin" "$t/secret.bin" "file://$t/secret.bin" "../../../../../../../../etc/passwd"; do
  u=$((u + 1))
  gltf | sed "s|\"uri\":\"[^\"]*\"|\"uri\":\"$uri\"|; s|\"byteLength\":96|\"byteLength\":36|" > "$t/asset/u$u.gltf"
  bad "gltf-uri-$u" 1 "uri '.*' (leaves the asset's folder|is an absolute path|is not a relative path \\(it has a URI scheme\\))" -- "$D" skin "$t/asset/u$u.gltf" --out "$t/out/x.obj"
done
ln -s "$t/secret.bin" "$t/asset/link.bin"
gltf | sed 's|"uri":"[^"]*"|"uri":"link.bin"|; s|"byteLength":96|"byteLength":36|' > "$t/asset/link.gltf"
bad gltf-uri-symlink 1 "through a symbolic link" -- "$D" skin "$t/asset/link.gltf" --out "$t/out/x.obj"
gltf | sed 's|"uri":"[^"]*"|"uri":"nope.bin"|' > "$t/asset/missing.gltf"
bad gltf-uri-missing 1 "nope.bin" -- "$D" skin "$t/asset/missing.gltf" --out "$t/out/x.obj"

# ----------------------------------------------------------------- GLB
glb() { # glb MAGIC VERSION LENGTH_DELTA CHUNK_TYPE: a GLB around {"asset":...}
  j='{"asset":{"version":"2.0"}}     '
  len=$((20 + ${#j} + $3))
  printf '%s' "$1"
  printf "\\$(printf %03o $(($2 & 255)))\\0\\0\\0"
  printf "\\$(printf %03o $((len & 255)))\\$(printf %03o $(((len >> 8) & 255)))\\0\\0"
  printf "\\$(printf %03o ${#j})\\0\\0\\0%s%s" "$4" "$j"
}
glb glTF 2 0 JSON > "$t/ok.glb"
bad glb-ok-loads 0 "draws +0" -- "$D" info "$t/ok.glb"
pass=$((pass - 1)) # (a control, not a corpus case)
n=$((n - 1))
glb glTF 1 0 JSON > "$t/v1.glb"
bad glb-version-1 1 "container version 1" -- "$D" info "$t/v1.glb"
glb glTX 2 0 JSON > "$t/magic.glb"
bad glb-bad-magic 1 "neither the GLB magic" -- "$D" info "$t/magic.glb"
glb glTF 2 400 JSON > "$t/long.glb"
bad glb-length-past-data 1 "the header's length is" -- "$D" info "$t/long.glb"
glb glTF 2 0 BIN_ > "$t/chunk.glb"
bad glb-first-chunk-bin 1 "the first chunk has type" -- "$D" info "$t/chunk.glb"
"$D" demo --out "$t/demo" --frames 2 --quiet > /dev/null 2>&1
for cut in 12 19 100 1000; do
  head -c $cut "$t/demo/demo_rig.glb" > "$t/cut$cut.glb"
  bad "glb-cut-$cut" 1 "GLB: ($cut bytes, too short for the header and a chunk|the header.s length is [0-9]+ bytes, the data has $cut)" -- "$D" skin "$t/cut$cut.glb" --out "$t/out/x.obj"
done

# ---------------------------------------------------------- mesh files
m() { # m NAME STATUS PATTERN EXT CONTENT(printf format)
  printf "$5" > "$t/$1.$4"
  bad "mesh-$1" "$2" "$3" -- "$D" arap "$t/$1.$4" --handles "$t/h0.txt" --out "$t/out/x.obj"
}
printf 'fixed 0\n' > "$t/h0.txt"
m obj-nan 1 "vertex 1 coordinate 0 is not finite" obj 'v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n'
m obj-inf 1 "coordinate 2 is not finite" obj 'v 0 0 inf\nv 1 0 0\nv 0 1 0\nf 1 2 3\n'
m obj-two-coords 1 "vertex 0 needs 3 coordinates" obj 'v 0 0\n'
m obj-index-zero 1 "face corner 0 refers to vertex 0" obj 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n'
m obj-index-past 1 "refers to vertex 9; 3 vertices are defined" obj 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n'
m obj-negative-past 1 "refers to vertex" obj 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -7\n'
m obj-normal-inf 1 "normal coordinate 1 is not finite" obj 'v 0 0 0\nvn 0 inf 0\n'
m obj-no-vertices 1 "no vertices" obj '# nothing\n'
m obj-empty 1 "the file is empty" obj ''
m ply-no-header-end 1 "no 'end_header'" ply 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n'
m ply-not-ply 1 "not a PLY file" ply 'plywood\n'
m ply-bad-format 1 "unknown PLY format 'binary_middle_endian'" ply 'ply\nformat binary_middle_endian 1.0\nend_header\n'
m ply-bad-version 1 "unsupported PLY version '2.0'" ply 'ply\nformat ascii 2.0\nend_header\n'
m ply-bad-type 1 "unknown PLY property type 'quaternion'" ply 'ply\nformat ascii 1.0\nelement vertex 1\nproperty quaternion x\nend_header\n0\n'
m ply-negative-count 1 "element 'vertex' has a signed count" ply 'ply\nformat ascii 1.0\nelement vertex -3\nproperty float x\nend_header\n'
m ply-count-past-file 1 "claims 999999999 entries" ply 'ply\nformat ascii 1.0\nelement vertex 999999999\nproperty float x\nend_header\n'
m ply-edge-element 1 "PLY element 'edge' is not supported" ply 'ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement edge 0\nproperty int vertex1\nend_header\n0 0 0\n'
m ply-property-first 1 "a property before any element" ply 'ply\nformat ascii 1.0\nproperty float x\nelement vertex 1\nend_header\n0\n'
m ply-short-binary 1 "truncated or malformed PLY body" ply 'ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nend_header\n0123456789ab'
m ply-short-ascii 1 "in element 'vertex' 2" ply 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n'
m ply-face-past 1 "face 0 corner 2 refers to vertex 5 of 3" ply 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n'
m ply-control-header 1 "is not printable ASCII" ply 'ply\nformat ascii 1.0\ncomment \033[2J\nend_header\n'
m off-huge 1 "claims 99999999 vertices" off 'OFF\n99999999 1 0\n0 0 0\n'
m off-negative 1 "a signed count in the OFF header" off 'OFF\n-3 1 0\n0 0 0\n'
m off-truncated 1 "truncated: 3 of 3 vertices and 1 of 10 faces" off 'OFF\n3 10 1 4\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n'
m off-face-past 1 "face 0 corner 2 refers to vertex 3 of 3" off 'OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n'
m off-binary 1 "binary OFF is not supported" off 'OFF BINARY\n'
m off-one-line 1 "the counts must be on the line after" off 'OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n'
m off-trailing 1 "data after the 1 declared faces" off 'OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n7 7\n'
m off-colours 1 "face colours are not supported" off 'OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 255\n'
m off-coff 1 "'COFF' files are not supported" off 'COFF\n1 0 0\n0 0 0 1 1 1 1\n'
m off-junk 1 "expected only numbers on this line" off 'OFF\n3 1 0\n0 0 0 x\n1 0 0\n0 1 0\n3 0 1 2\n'
m off-not-off 1 "not an OFF file" off 'HELLO\n'
m stl-zzz 1 "facet 0: expected 'vertex' and 3 finite numbers, found 'vertex 0 0 zzz'" stl 'solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 zzz\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n'
m stl-two-vertices 1 "expected 'vertex'" stl 'solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid x\n'
m stl-cut 1 "facet 0 is cut off at the end of the file" stl 'solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n'
m stl-after-end 1 "text after 'endsolid'" stl 'solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\nfacet\n'
m stl-no-endsolid 1 "no 'endsolid' line" stl 'solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n'
m stl-no-facets 1 "has no facets" stl 'solid x\nendsolid x\n'
m stl-vertex-nan 1 "3 finite numbers" stl 'solid x\nfacet normal 0 0 1\nouter loop\nvertex nan 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n'
m stl-tiny-binary 1 "not an STL file" stl '\001\002'
{ head -c 80 /dev/zero; printf '\002\0\0\0'; head -c 50 /dev/zero; } > "$t/short.stl"
bad mesh-stl-binary-count 1 "header says 2 triangles \\(184 bytes\\), the file has 134" -- "$D" info "$t/short.stl"
m unknown-ext 1 "unknown mesh extension '.xyz'" xyz 'v 0 0 0\n'

# ------------------------------------------------------------- handles
cyl="$t/demo/demo_lbs_0000.obj"
hf() { # hf NAME PATTERN CONTENT
  printf "$3" > "$t/h-$1.txt"
  bad "handles-$1" 1 "$2" -- "$D" arap "$cyl" --handles "$t/h-$1.txt" --out "$t/out/x.obj"
}
hf unknown-directive "h-unknown-directive.txt:1: unknown directive 'shove'" 'shove 7\n'
hf vertex-past "vertex 5000 is not below the vertex count 3120" 'fixed 5000\n'
hf vertex-twice "vertex 40 is given twice \\(first on line 1\\)" 'fixed 40\nfixed 40\n'
hf empty "no handles in the file" '# nothing\n'
hf not-a-range "'4x' is not a vertex index or range A-B" 'fixed 4x 7\n'
hf control-bytes "unknown directive 'sh\\\\x1b\\[2Jove'" 'sh\033[2Jove 7\n'
hf move-many "move takes one vertex" 'move 0-4 1 2 3\n'
hf move-nan "h-move-nan.txt:1: move needs 3 finite numbers after the vertices" 'move 3 nan 0 0\n'
hf offset-past-float "h-offset-past-float.txt:1: offset: vertex 1's target coordinate 2 is not finite in float" 'offset 1 0 0 1e67\n'
hf move-past-float "h-move-past-float.txt:1: move: vertex 3's target coordinate 0 is not finite in float" 'move 3 1e39 0 0\n'
hf rotate-short "h-rotate-short.txt:1: rotate needs at least one vertex and 7 numbers" 'rotate 0-3 0 0 1\n'
bad handles-missing 1 "cannot open" -- "$D" arap "$cyl" --handles "$t/nope.txt" --out "$t/out/x.obj"

# ------------------------------------------------------- point tables
pf() { # pf NAME PATTERN CONTENT
  printf "$3" > "$t/p-$1.txt"
  bad "points-$1" 1 "$2" -- "$D" rbf --points "$t/p-$1.txt" --dim 2 --queries "$t/q.txt" --out "$t/out/r.txt"
}
printf '0.5 0.5\n' > "$t/q.txt"
pf ragged "p-ragged.txt:2: 2 numbers, earlier lines have 3" '0 0 1\n1 0\n'
pf nan "'nan' is not a finite float" '0 0 1\nnan 0 2\n'
pf word "'abc' is not a finite float" '0 0 1\nabc 1 2\n'
pf past-float "p-past-float.txt:2: '1e39' is not a finite float" '0 0 1\n1e39 1 2\n'
pf empty "no data lines" '# nothing\n'
pf control "'\\\\x1b\\[2J' is not a finite float" '0 0 1\n\033[2J 1 2\n'
pf coincide "centers 0 and 1 coincide" '0 0 1\n0 0 2\n1 1 3\n'
awk 'BEGIN { printf "1"; for (i = 0; i < 9000; ++i) printf " 1"; print "" }' > "$t/p-long.txt"
bad points-long-line 1 "line longer than" -- "$D" rbf --points "$t/p-long.txt" --dim 2 --queries "$t/q.txt" --out "$t/out/r.txt"

# ----------------------------------------------------------------- .tet
tf() { # tf NAME PATTERN CONTENT
  printf "$3" > "$t/$1.tet"
  bad "tet-$1" 1 "$2" -- "$D" interpolate "$t/$1.tet" "$t/good.tet" --t 0.5 --out "$t/out/x.tet"
}
printf 'tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 3\n' > "$t/good.tet"
tf vertex-past "tet 0: vertex 7 is not below the vertex count 4" 'tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 7\n'
tf bad-header "bad-header.tet:1: expected the header .tet 1." 'tetra 9\n'
tf nan "nan.tet:4: vertex 1 is not finite" 'tet 1\nvertices 4\n0 0 0\nnan 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 3\n'
tf short "short.tet:4: vertex 2: expected three numbers" 'tet 1\nvertices 4\n0 0 0\n1 0 0\n'
tf huge-count "huge-count.tet:2: expected .vertices N. with N >= 1" 'tet 1\nvertices 99999999999\n'
tf words "words.tet:4: vertex 1: expected three numbers" 'tet 1\nvertices 4\n0 0 0\n1 zero 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 3\n'

# ------------------------------------------------------------- lattices
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n' > "$t/m.obj"
lh='ffd 1 1 1\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n'
l8='0 0 0\n0 0 1\n0 1 0\n0 1 1\n1 0 0\n1 0 1\n1 1 0\n1 1 1\n'
lf() { # lf NAME PATTERN CONTENT
  printf "$3" > "$t/$1.lat"
  bad "lattice-$1" 1 "$2" -- "$D" ffd "$t/m.obj" --lattice "$t/$1.lat" --out "$t/out/x.obj"
}
lf empty "empty.lat:0: expected the header .ffd L M N" ''
lf header "header.lat:1: expected the header .ffd L M N \[bernstein\|bspline\]." 'lattice 1 1 1\n'
lf basis "basis.lat:1: unknown basis .nurbs." 'ffd 1 1 1 nurbs\n'
lf control-basis 'control-basis.lat:1: unknown basis .\\x1b\[31m.' 'ffd 1 1 1 \033[31m\n'
lf negative "negative.lat:1: L, M, N are counts; got -2 1 1" 'ffd -2 1 1\n'
lf zero-degree "zero-degree.lat:1: 0 x 1 x 1 degrees: each of L, M, N in 1..16" 'ffd 0 1 1\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n'
lf degree-17 "degree-17.lat:1: 17 x 1 x 1 degrees" 'ffd 17 1 1\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n'
lf segments "segments.lat:1: 2000 x 1 x 1 segments: each of L, M, N in 1..1024" 'ffd 2000 1 1 bspline\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n'
lf too-many "too-many.lat:1: 1024 x 1024 x 1024 segments: each of L, M, N in 1..1024 and at most 4194304 control points" 'ffd 1024 1024 1024 bspline\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n'
lf no-origin "no-origin.lat:2: expected .origin x y z." 'ffd 1 1 1\ns 1 0 0\n'
lf short-edge "short-edge.lat:4: expected .t x y z." 'ffd 1 1 1\norigin 0 0 0\ns 1 0 0\nt 0 1\n'
lf coplanar "coplanar.lat:1: the edge vectors S, T, U are coplanar" 'ffd 1 1 1\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 1 1 0\n'
lf zero-edge "zero-edge.lat:1: the edge vectors S, T, U are coplanar" 'ffd 1 1 1\norigin 0 0 0\ns 0 0 0\nt 0 1 0\nu 0 0 1\n'
lf nan-frame "nan-frame.lat:1: the origin or an edge vector is not finite" 'ffd 1 1 1\norigin 0 0 0\ns 1 0 0\nt 0 inf 0\nu 0 0 1\n'
lf few "few.lat:6: 1 control points, expected \(L\+1\)\(M\+1\)\(N\+1\) = 8" "$lh"'0 0 0\n'
lf cannot-fit "cannot-fit.lat:1: 4913 control points cannot fit in a" 'ffd 16 16 16\norigin 0 0 0\ns 1 0 0\nt 0 1 0\nu 0 0 1\n'
lf nan-point "nan-point.lat:8: control point 2 is not a finite float" "$lh"'0 0 0\n0 0 1\nnan 1 0\n0 1 1\n1 0 0\n1 0 1\n1 1 0\n1 1 1\n'
lf huge-point "huge-point.lat:6: control point 0 is not a finite float" "$lh"'1e39 0 0\n0 0 1\n0 1 0\n0 1 1\n1 0 0\n1 0 1\n1 1 0\n1 1 1\n'
lf words "words.lat:7: control point 1: expected .x y z." "$lh"'0 0 0\n0 zero 1\n'
lf extra "extra.lat:14: text after the last of 8 control points" "$lh$l8"'9 9 9\n'
bad lattice-missing 1 "nope.lat: cannot open" -- "$D" ffd "$t/m.obj" --lattice "$t/nope.lat" --out "$t/out/x.obj"
bad lattice-usage 2 "exactly one of --lattice and --make-lattice" -- "$D" ffd "$t/m.obj" --out "$t/out/x.obj"
bad lattice-make-dims 2 "--make-lattice '2,x': expected three whole numbers" -- "$D" ffd "$t/m.obj" --make-lattice 2,x --out "$t/out/l.lat"
bad lattice-make-zero 1 "df_lattice_make: 0 x 2 x 2 degrees" -- "$D" ffd "$t/m.obj" --make-lattice 0,2,2 --out "$t/out/l.lat"

# ---------------------------------------------------------------- cages
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n' > "$t/tet.obj"
cf() { # cf NAME PATTERN CONTENT: a bad rest cage (also the deformed one)
  printf "$3" > "$t/$1.obj"
  bad "cage-$1" 1 "$2" -- "$D" cage "$t/m.obj" --cage "$t/$1.obj" --deformed "$t/$1.obj" --out "$t/out/x.obj"
}
cf open "cage edge \([0-9]+, [0-9]+\) of face [0-9]+ has no other face: the cage is not closed" 'v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\nf 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 3 4 8 7\nf 2 3 7 6\n'
cf flipped "runs the same way in faces .*inconsistently oriented" 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 4 3\nf 2 3 4\n'
cf few-faces "a 3D cage needs at least 4 faces \(has 2\)" 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\n'
cf bowtie "cage edges 0 and 2 cross: not a simple polygon" 'v 0 0 0\nv 1 1 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 4\n'
cf two-polygons "two-polygons.obj is flat \(z = 0\) with 2 faces: a 2D cage is one polygon face" 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n'
cf nan "nan.obj:2: vertex 1 coordinate 0 is not finite" 'v 0 0 0\nv nan 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n'
bad cage-wachspress-3d 1 "in 3D, mean value, Green or \(tetrahedron\) barycentric coordinates" -- "$D" cage "$t/m.obj" --cage "$t/tet.obj" --deformed "$t/tet.obj" --coords wachspress --out "$t/out/x.obj"
bad cage-usage 2 "give --cage, --deformed and --out" -- "$D" cage "$t/m.obj" --cage "$t/tet.obj" --out "$t/out/x.obj"
bad cage-coords 2 "--coords" -- "$D" cage "$t/m.obj" --cage "$t/tet.obj" --deformed "$t/tet.obj" --coords biharmonic --out "$t/out/x.obj"
bad cage-green-outside 1 "point [0-9]+ .* is not inside the cage: Green coordinates are built for interior points" -- "$D" cage "$t/m.obj" --cage "$t/tet.obj" --deformed "$t/tet.obj" --coords green --out "$t/out/x.obj"

# -------------------------------------------------------------- .dfbody
"$D" smpl --synthetic --write-model "$t/body.dfbody" -q > /dev/null 2>&1
bf() { # bf NAME PATTERN: $t/$1.dfbody made by the caller
  bad "body-$1" 1 "$2" -- "$D" smpl --model "$t/$1.dfbody" --out "$t/out/b.obj"
}
head -c 1000 "$t/body.dfbody" > "$t/truncated.dfbody"
bf truncated "truncated.dfbody: truncated or padded: 936 payload bytes, the header.s counts need"
{ cat "$t/body.dfbody"; printf 'xx'; } > "$t/padded.dfbody"
bf padded "padded.dfbody: truncated or padded: [0-9]+ payload bytes"
{ printf 'NOTABODY'; tail -c +9 "$t/body.dfbody"; } > "$t/bad-magic.dfbody"
bf bad-magic "bad-magic.dfbody: not a libdeform body model \\(no DFBODY magic\\)"
{ head -c 8 "$t/body.dfbody"; printf '\011\0\0\0'; tail -c +13 "$t/body.dfbody"; } > "$t/bad-version.dfbody"
bf bad-version "bad-version.dfbody: .*version 9"
head -c 10 "$t/body.dfbody" > "$t/tiny.dfbody"
bf tiny "tiny.dfbody: truncated or bad header \\(10 bytes, the header alone is 64\\)"
{ head -c 16 "$t/body.dfbody"; printf '\377\377\377\177'; tail -c +21 "$t/body.dfbody"; } > "$t/counts.dfbody"
bf counts "counts.dfbody: header counts out of range \\(vertices 2147483647"

# ------------------------------------------------- skeletons (deform weights)
sf() { # sf NAME PATTERN CONTENT
  printf "$3" > "$t/$1.skel"
  bad "skeleton-$1" 1 "$2" -- "$D" weights "$t/m.obj" --skeleton "$t/$1.skel" --method idw --out "$t/out/x.glb" --weights-out "$t/out/w.txt"
}
sf no-joints "no-joints.skel: no joints" '# only a comment\n'
sf unknown-parent "unknown-parent.skel:2: parent .hip. of joint .spine. is not a joint of an earlier line" 'joint hips - 0 0 0\njoint spine hip 0 1 0\n'
sf forward-parent "forward-parent.skel:1: parent .spine. of joint .hips. is not a joint of an earlier line" 'joint hips spine 0 0 0\njoint spine - 0 1 0\n'
sf twice "twice.skel:2: joint .a. is named twice" 'joint a - 0 0 0\njoint a a 0 1 0\n'
sf short "short.skel:1: expected .joint NAME PARENT x y z." 'joint a - 0 0\n'
sf extra "extra.skel:1: expected .joint NAME PARENT x y z." 'joint a - 0 0 0 0\n'
sf keyword "keyword.skel:1: expected .joint NAME PARENT x y z." 'bone a - 0 0 0\n'
sf name "name.skel:1: joint name .a/b.: 1..63 of" 'joint a/b - 0 0 0\n'
sf long-name "long-name.skel:1: joint name" "joint $(printf 'x%.0s' $(seq 70)) - 0 0 0\n"
sf nan "nan.skel:1: joint .a.: its head is not a finite float" 'joint a - 0 nan 0\n'
sf huge "huge.skel:1: joint .a.: its head is not a finite float" 'joint a - 0 1e39 0\n'
sf control "control.skel:1: expected" 'joint\001a - 0 0 0\n'
awk 'BEGIN { print "joint j0 - 0 0 0"; for (i = 1; i <= 1024; ++i) printf "joint j%d j%d 0 %d 0\n", i, i - 1, i }' > "$t/many.skel"
bad skeleton-too-many 1 "many.skel:1025: more than 1024 joints" -- "$D" weights "$t/m.obj" --skeleton "$t/many.skel" --method idw --weights-out "$t/out/w.txt"
bad skeleton-missing 1 "nope.skel: cannot open" -- "$D" weights "$t/m.obj" --skeleton "$t/nope.skel" --weights-out "$t/out/w.txt"
bad weights-method 2 "--method" -- "$D" weights "$t/m.obj" --skeleton "$t/nope.skel" --method voronoi --weights-out "$t/out/w.txt"

# ------------------------------------------------------ MEDIT .mesh files
mf() { # mf NAME PATTERN CONTENT
  printf "$3" > "$t/$1.mesh"
  bad "medit-$1" 1 "$2" -- "$D" weights "$t/$1.mesh" --handles "$t/h2.txt" --method idw --weights-out "$t/out/w.txt"
}
printf '0 0 0\n1 1 1\n' > "$t/h2.txt"
mh='MeshVersionFormatted 1\nDimension 3\nVertices\n4\n0 0 0 0\n1 0 0 0\n0 1 0 0\n0 0 1 0\n'
mf dim2 "dim2.mesh:2: .Dimension 3. expected" 'MeshVersionFormatted 1\nDimension 2\n'
mf no-version "no-version.mesh:1: Vertices before MeshVersionFormatted and Dimension" 'Vertices 1\n0 0 0 0\n'
mf keyword "keyword.mesh:3: unknown keyword .Vertexes." 'MeshVersionFormatted 1\nDimension 3\nVertexes 1\n'
mf nan "nan.mesh:5: vertex 1 is not a finite float" 'MeshVersionFormatted 1\nDimension 3\nVertices\n1\nnan 0 0 0\nEnd\n'
mf word "word.mesh:5: vertex 1: .x. is not a number" 'MeshVersionFormatted 1\nDimension 3\nVertices\n1\nx 0 0 0\nEnd\n'
mf index "index.mesh:11: tetrahedron 1: vertex .9. is not in 1..4" "${mh}Tetrahedra\n1\n1 2 3 9 0\nEnd\n"
mf zero-index "zero-index.mesh:11: tetrahedron 1: vertex .0. is not in 1..4" "${mh}Tetrahedra\n1\n0 1 2 3 0\nEnd\n"
mf no-tets "no-tets.mesh: no Tetrahedra section" "${mh}End\n"
mf no-end "no-end.mesh:[0-9]+: no .End." "${mh}Tetrahedra\n1\n1 2 3 4 0\n"
mf huge-count "huge-count.mesh:3: Vertices: expected a count of 1 or more that fits in the file" 'MeshVersionFormatted 1\nDimension 3\nVertices 4000000000\n'
mf truncated "truncated.mesh:[0-9]+: the file ends inside Vertices" 'MeshVersionFormatted 1\nDimension 3\nVertices\n3\n0 0 0 0\n'
mf twice "twice.mesh:9: a second Vertices section" "${mh}Vertices\n1\n0 0 0 0\nEnd\n"
mf skip-short "skip-short.mesh:[0-9]+: the file ends inside Triangles" "${mh}Triangles\n2\n1 2 3 0\n"

echo "corpus: $n cases"
echo "corpus: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
