// tinygltf shim (C++17): parses glTF 2.0 into the plain C mirror of
// gltf_io.h and writes one back. Every exception is caught here. Indices
// and sizes are copied as the file states them; host/gltf.c validates.
#include "gltf_io.h"
#include "shim.h"

#include <tiny_gltf.h>

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <climits>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <new>
#include <sstream>
#include <string>
#include <vector>

namespace {

using dfio::set_err;

// tinygltf's default ExpandFilePath runs wordexp() on URIs from the file;
// these callbacks take paths literally, read only when a base folder was
// given (never for in-memory parsing without one, e.g. the fuzzer), and
// keep every external file inside that folder: tinygltf hands them
// JoinPath(base, percent-decoded uri) and then JoinPath(".", uri), the
// current folder, which is refused outright. A refusal is kept to replace
// tinygltf's "File not found" with the reason.
struct FsState {
  bool allow;          // a base folder was given
  bool allow_outside;  // DFIO_GLTF_ALLOW_OUTSIDE: no confinement
  std::string base;    // the base folder as given ("" -> ".")
  std::string refusal; // the first refused uri's reason
};

bool is_dotdot_free(const std::string &uri) {
  size_t start = 0;
  while (start <= uri.size()) {
    size_t end = uri.find('/', start);
    if (end == std::string::npos) end = uri.size();
    if (uri.compare(start, end - start, "..") == 0) return false;
    start = end + 1;
  }
  return true;
}

bool has_scheme(const std::string &uri) {  // RFC 3986: ALPHA *( ALPHA / DIGIT / "+" / "-" / "." ) ":"
  if (uri.empty() || !std::isalpha(static_cast<unsigned char>(uri[0]))) return false;
  for (size_t i = 1; i < uri.size(); ++i) {
    unsigned char c = static_cast<unsigned char>(uri[i]);
    if (c == ':') return true;
    if (!std::isalnum(c) && c != '+' && c != '-' && c != '.') return false;
  }
  return false;
}

std::string printable(const std::string &s) {  // for messages: no control bytes, bounded
  std::string o;
  for (size_t i = 0; i < s.size() && o.size() < 200; ++i) {
    unsigned char c = static_cast<unsigned char>(s[i]);
    if (c < 32 || c == 127) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", c);
      o += hex;
    } else {
      o += static_cast<char>(c);
    }
  }
  if (o.size() >= 200) o += "...";
  return o;
}

// The file to open for `joined` (what tinygltf built), or "" when refused.
std::string confine(FsState *st, const std::string &joined) {
  if (!st->allow) return std::string();
  const std::string base = st->base.empty() ? std::string(".") : st->base;
  const std::string prefix = base.back() == '/' ? base : base + "/";
  if (joined.compare(0, prefix.size(), prefix) != 0) return std::string();  // tinygltf's "." fallback
  const std::string uri = joined.substr(prefix.size());
  auto refuse = [&](const char *why) {
    if (st->refusal.empty())
      st->refusal = "uri '" + printable(uri) + "' " + why +
                    " (external files are read only from the asset's folder; "
                    "DF_GLTF_ALLOW_OUTSIDE_PATHS / --allow-outside-paths lifts this)";
    return std::string();
  };
  if (uri.empty()) return refuse("is empty");
  if (st->allow_outside) return uri[0] == '/' ? uri : joined;
  if (uri[0] == '/') return refuse("is an absolute path");
  if (has_scheme(uri)) return refuse("is not a relative path (it has a URI scheme)");
  if (!is_dotdot_free(uri)) return refuse("leaves the asset's folder ('..')");
  // Symbolic links: the resolved file must still lie below the resolved folder.
  char *real_base = realpath(base.c_str(), nullptr);
  char *real_file = realpath(joined.c_str(), nullptr);
  std::string rb = real_base ? real_base : "", rf = real_file ? real_file : "";
  std::free(real_base);
  std::free(real_file);
  if (rf.empty()) return joined;  // does not exist: tinygltf reports it as missing
  if (rb.empty()) return refuse("cannot be checked (the asset's folder does not resolve)");
  const std::string rprefix = rb.back() == '/' ? rb : rb + "/";
  if (rf.compare(0, rprefix.size(), rprefix) != 0) return refuse("resolves (through a symbolic link) outside the asset's folder");
  return rf;
}

bool fs_exists(const std::string &path, void *) {
  if (path.empty()) return false;
  struct stat st;
  return stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}
std::string fs_expand(const std::string &path, void *user) { return confine(static_cast<FsState *>(user), path); }
bool fs_read(std::vector<unsigned char> *out, std::string *err, const std::string &path, void *user) {
  if (!static_cast<FsState *>(user)->allow || path.empty()) {
    if (err) *err += "external file '" + path + "' not read (no base folder)\n";
    return false;
  }
  FILE *f = std::fopen(path.c_str(), "rb");
  if (!f) {
    if (err) *err += "cannot open external file '" + path + "'\n";
    return false;
  }
  bool ok = std::fseek(f, 0, SEEK_END) == 0;
  long size = ok ? std::ftell(f) : -1;
  ok = ok && size >= 0 && size < INT_MAX && std::fseek(f, 0, SEEK_SET) == 0;
  if (ok) {
    out->resize(static_cast<size_t>(size));
    ok = size == 0 || std::fread(out->data(), 1, out->size(), f) == out->size();
  }
  std::fclose(f);
  if (!ok && err) *err += "cannot read external file '" + path + "'\n";
  return ok;
}
bool fs_write(std::string *err, const std::string &, const std::vector<unsigned char> &, void *) {
  if (err) *err += "external writes are disabled\n";
  return false;
}
bool no_images(tinygltf::Image *, const int, std::string *, std::string *, int, int, const unsigned char *, int,
               void *) {
  return true;  // images are not needed for deformation: not decoded
}

template <typename T>
T *alloc(size_t n) {
  void *p = std::calloc(n ? n : 1, sizeof(T));
  if (!p) throw std::bad_alloc();
  return static_cast<T *>(p);
}

char *dup(const std::string &s) {
  char *p = alloc<char>(s.size() + 1);
  std::memcpy(p, s.data(), s.size());
  return p;
}

int32_t idx(int v) { return v < 0 ? -1 : static_cast<int32_t>(v); }

uint32_t count32(size_t n, const char *what) {
  if (n > 0x7fffffffu) throw std::runtime_error(std::string("too many ") + what);
  return static_cast<uint32_t>(n);
}

void components_of(int type, dfio_gltf_accessor *a) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: a->components = 1; break;
    case TINYGLTF_TYPE_VEC2: a->components = 2; break;
    case TINYGLTF_TYPE_VEC3: a->components = 3; break;
    case TINYGLTF_TYPE_VEC4: a->components = 4; break;
    case TINYGLTF_TYPE_MAT2: a->components = 4, a->is_matrix = 1; break;
    case TINYGLTF_TYPE_MAT3: a->components = 9, a->is_matrix = 1; break;
    case TINYGLTF_TYPE_MAT4: a->components = 16, a->is_matrix = 1; break;
    default: a->components = 0;
  }
}

int attr(const std::map<std::string, int> &m, const char *name) {
  auto it = m.find(name);
  return it == m.end() ? -1 : idx(it->second);
}

void copy_vec(const std::vector<double> &v, double *dst, size_t n, const char *what, size_t node) {
  if (v.empty()) return;
  if (v.size() != n)
    throw std::runtime_error("node " + std::to_string(node) + ": " + what + " has " + std::to_string(v.size()) +
                             " numbers, expected " + std::to_string(n));
  for (size_t i = 0; i < n; ++i) dst[i] = v[i];
}

void convert(const tinygltf::Model &m, dfio_gltf *d) {
  d->default_scene = idx(m.defaultScene);
  d->generator = dup(m.asset.generator);
  d->material_count = count32(m.materials.size(), "materials");

  d->buffer_count = count32(m.buffers.size(), "buffers");
  d->buffers = alloc<dfio_gltf_buffer>(d->buffer_count);
  for (size_t i = 0; i < m.buffers.size(); ++i) {
    const auto &b = m.buffers[i];
    d->buffers[i].size = b.data.size();
    d->buffers[i].byte_length = b.data.size();
    d->buffers[i].data = alloc<uint8_t>(b.data.size());
    if (!b.data.empty()) std::memcpy(d->buffers[i].data, b.data.data(), b.data.size());
  }
  d->view_count = count32(m.bufferViews.size(), "bufferViews");
  d->views = alloc<dfio_gltf_view>(d->view_count);
  for (size_t i = 0; i < m.bufferViews.size(); ++i) {
    const auto &v = m.bufferViews[i];
    d->views[i] = {idx(v.buffer), v.byteOffset, v.byteLength, v.byteStride};
  }
  d->accessor_count = count32(m.accessors.size(), "accessors");
  d->accessors = alloc<dfio_gltf_accessor>(d->accessor_count);
  for (size_t i = 0; i < m.accessors.size(); ++i) {
    const auto &a = m.accessors[i];
    dfio_gltf_accessor *o = &d->accessors[i];
    o->view = idx(a.bufferView);
    o->offset = a.byteOffset;
    o->component_type = a.componentType;
    components_of(a.type, o);
    o->normalized = a.normalized;
    o->count = a.count;
    if (a.sparse.isSparse) {
      o->sparse = 1;
      o->sparse_count = a.sparse.count < 0 ? SIZE_MAX : static_cast<size_t>(a.sparse.count);
      o->sparse_index_view = idx(a.sparse.indices.bufferView);
      o->sparse_index_type = a.sparse.indices.componentType;
      o->sparse_index_offset = a.sparse.indices.byteOffset < 0 ? SIZE_MAX : a.sparse.indices.byteOffset;
      o->sparse_value_view = idx(a.sparse.values.bufferView);
      o->sparse_value_offset = a.sparse.values.byteOffset < 0 ? SIZE_MAX : a.sparse.values.byteOffset;
    }
  }
  d->mesh_count = count32(m.meshes.size(), "meshes");
  d->meshes = alloc<dfio_gltf_mesh>(d->mesh_count);
  for (size_t i = 0; i < m.meshes.size(); ++i) {
    const auto &me = m.meshes[i];
    dfio_gltf_mesh *o = &d->meshes[i];
    o->name = dup(me.name);
    o->primitive_count = count32(me.primitives.size(), "primitives");
    o->primitives = alloc<dfio_gltf_primitive>(o->primitive_count);
    for (size_t p = 0; p < me.primitives.size(); ++p) {
      const auto &pr = me.primitives[p];
      dfio_gltf_primitive *op = &o->primitives[p];
      op->position = attr(pr.attributes, "POSITION");
      op->normal = attr(pr.attributes, "NORMAL");
      op->tangent = attr(pr.attributes, "TANGENT");
      op->indices = idx(pr.indices);
      op->material = idx(pr.material);
      op->mode = pr.mode < 0 ? 4 : pr.mode;
      for (uint32_t s = 0;; ++s) {
        std::string jn = "JOINTS_" + std::to_string(s), wn = "WEIGHTS_" + std::to_string(s);
        int j = attr(pr.attributes, jn.c_str()), w = attr(pr.attributes, wn.c_str());
        if (j < 0 && w < 0) break;
        if (s >= DFIO_GLTF_MAX_SETS) {
          ++op->extra_sets;
          continue;
        }
        op->joints[s] = j;
        op->weights[s] = w;
        op->set_count = s + 1;
      }
      op->target_count = count32(pr.targets.size(), "targets");
      op->targets = alloc<dfio_gltf_target>(op->target_count);
      for (size_t t = 0; t < pr.targets.size(); ++t) {
        op->targets[t].position = attr(pr.targets[t], "POSITION");
        op->targets[t].normal = attr(pr.targets[t], "NORMAL");
        op->targets[t].tangent = attr(pr.targets[t], "TANGENT");
      }
    }
    o->weight_count = count32(me.weights.size(), "weights");
    o->weights = alloc<double>(o->weight_count);
    for (size_t w = 0; w < me.weights.size(); ++w) o->weights[w] = me.weights[w];
    if (me.extras.Has("targetNames") && me.extras.Get("targetNames").IsArray()) {
      const auto &names = me.extras.Get("targetNames");
      o->target_name_count = count32(names.ArrayLen(), "targetNames");
      o->target_names = alloc<char *>(o->target_name_count);
      for (uint32_t k = 0; k < o->target_name_count; ++k)
        o->target_names[k] = dup(names.Get(k).IsString() ? names.Get(k).Get<std::string>() : std::string());
    }
  }
  d->node_count = count32(m.nodes.size(), "nodes");
  d->nodes = alloc<dfio_gltf_node>(d->node_count);
  for (size_t i = 0; i < m.nodes.size(); ++i) {
    const auto &n = m.nodes[i];
    dfio_gltf_node *o = &d->nodes[i];
    o->name = dup(n.name);
    o->mesh = idx(n.mesh);
    o->skin = idx(n.skin);
    o->r[3] = 1;
    o->s[0] = o->s[1] = o->s[2] = 1;
    copy_vec(n.translation, o->t, 3, "translation", i);
    copy_vec(n.rotation, o->r, 4, "rotation", i);
    copy_vec(n.scale, o->s, 3, "scale", i);
    if (!n.matrix.empty()) {
      copy_vec(n.matrix, o->matrix, 16, "matrix", i);
      o->has_matrix = 1;
    }
    o->child_count = count32(n.children.size(), "children");
    o->children = alloc<int32_t>(o->child_count);
    for (size_t c = 0; c < n.children.size(); ++c) o->children[c] = idx(n.children[c]);
    o->weight_count = count32(n.weights.size(), "weights");
    o->weights = alloc<double>(o->weight_count);
    for (size_t w = 0; w < n.weights.size(); ++w) o->weights[w] = n.weights[w];
  }
  d->skin_count = count32(m.skins.size(), "skins");
  d->skins = alloc<dfio_gltf_skin>(d->skin_count);
  for (size_t i = 0; i < m.skins.size(); ++i) {
    const auto &s = m.skins[i];
    dfio_gltf_skin *o = &d->skins[i];
    o->name = dup(s.name);
    o->inverse_bind = idx(s.inverseBindMatrices);
    o->skeleton = idx(s.skeleton);
    o->joint_count = count32(s.joints.size(), "joints");
    o->joints = alloc<int32_t>(o->joint_count);
    for (size_t j = 0; j < s.joints.size(); ++j) o->joints[j] = idx(s.joints[j]);
  }
  d->animation_count = count32(m.animations.size(), "animations");
  d->animations = alloc<dfio_gltf_animation>(d->animation_count);
  for (size_t i = 0; i < m.animations.size(); ++i) {
    const auto &a = m.animations[i];
    dfio_gltf_animation *o = &d->animations[i];
    o->name = dup(a.name);
    o->sampler_count = count32(a.samplers.size(), "samplers");
    o->samplers = alloc<dfio_gltf_sampler>(o->sampler_count);
    for (size_t s = 0; s < a.samplers.size(); ++s) {
      const auto &sm = a.samplers[s];
      const std::string &ip = sm.interpolation;
      o->samplers[s] = {idx(sm.input), idx(sm.output),
                        ip == "LINEAR"        ? DFIO_INTERP_LINEAR
                        : ip == "STEP"        ? DFIO_INTERP_STEP
                        : ip == "CUBICSPLINE" ? DFIO_INTERP_CUBICSPLINE
                                              : DFIO_INTERP_UNKNOWN};
    }
    o->channel_count = count32(a.channels.size(), "channels");
    o->channels = alloc<dfio_gltf_channel>(o->channel_count);
    for (size_t c = 0; c < a.channels.size(); ++c) {
      const auto &ch = a.channels[c];
      const std::string &p = ch.target_path;
      o->channels[c] = {idx(ch.sampler), idx(ch.target_node),
                        p == "translation" ? DFIO_PATH_TRANSLATION
                        : p == "rotation"  ? DFIO_PATH_ROTATION
                        : p == "scale"     ? DFIO_PATH_SCALE
                        : p == "weights"   ? DFIO_PATH_WEIGHTS
                                           : DFIO_PATH_UNKNOWN};
    }
  }
  d->scene_count = count32(m.scenes.size(), "scenes");
  d->scenes = alloc<dfio_gltf_scene>(d->scene_count);
  for (size_t i = 0; i < m.scenes.size(); ++i) {
    d->scenes[i].name = dup(m.scenes[i].name);
    d->scenes[i].node_count = count32(m.scenes[i].nodes.size(), "scene nodes");
    d->scenes[i].nodes = alloc<int32_t>(d->scenes[i].node_count);
    for (size_t k = 0; k < m.scenes[i].nodes.size(); ++k) d->scenes[i].nodes[k] = idx(m.scenes[i].nodes[k]);
  }
  d->required_count = count32(m.extensionsRequired.size(), "extensions");
  d->required = alloc<char *>(d->required_count);
  for (size_t i = 0; i < m.extensionsRequired.size(); ++i) d->required[i] = dup(m.extensionsRequired[i]);
  d->used_count = count32(m.extensionsUsed.size(), "extensions");
  d->used = alloc<char *>(d->used_count);
  for (size_t i = 0; i < m.extensionsUsed.size(); ++i) d->used[i] = dup(m.extensionsUsed[i]);
}

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  for (char &c : s)
    if (c == '\n') c = ';';
  return s;
}

// The C document as a tinygltf model (for writing).
tinygltf::Model to_model(const dfio_gltf *d) {
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.asset.generator = d->generator ? d->generator : "libdeform";
  for (uint32_t i = 0; i < d->buffer_count; ++i) {
    tinygltf::Buffer b;
    b.data.assign(d->buffers[i].data, d->buffers[i].data + d->buffers[i].size);
    m.buffers.push_back(std::move(b));
  }
  for (uint32_t i = 0; i < d->view_count; ++i) {
    tinygltf::BufferView v;
    v.buffer = d->views[i].buffer;
    v.byteOffset = d->views[i].offset;
    v.byteLength = d->views[i].length;
    v.byteStride = d->views[i].stride;
    m.bufferViews.push_back(v);
  }
  for (uint32_t i = 0; i < d->accessor_count; ++i) {
    const dfio_gltf_accessor &a = d->accessors[i];
    tinygltf::Accessor o;
    o.bufferView = a.view;
    o.byteOffset = a.offset;
    o.componentType = a.component_type;
    o.normalized = a.normalized != 0;
    o.count = a.count;
    switch (a.components) {
      case 1: o.type = TINYGLTF_TYPE_SCALAR; break;
      case 2: o.type = TINYGLTF_TYPE_VEC2; break;
      case 3: o.type = TINYGLTF_TYPE_VEC3; break;
      case 4: o.type = a.is_matrix ? TINYGLTF_TYPE_MAT2 : TINYGLTF_TYPE_VEC4; break;
      case 9: o.type = TINYGLTF_TYPE_MAT3; break;
      default: o.type = TINYGLTF_TYPE_MAT4; break;
    }
    if (a.has_bounds) {
      o.minValues.assign(a.min, a.min + a.components);
      o.maxValues.assign(a.max, a.max + a.components);
    }
    if (a.sparse) {
      o.sparse.isSparse = true;
      o.sparse.count = static_cast<int>(a.sparse_count);
      o.sparse.indices.bufferView = a.sparse_index_view;
      o.sparse.indices.byteOffset = static_cast<int>(a.sparse_index_offset);
      o.sparse.indices.componentType = a.sparse_index_type;
      o.sparse.values.bufferView = a.sparse_value_view;
      o.sparse.values.byteOffset = static_cast<int>(a.sparse_value_offset);
    }
    m.accessors.push_back(o);
  }
  for (uint32_t i = 0; i < d->mesh_count; ++i) {
    const dfio_gltf_mesh &me = d->meshes[i];
    tinygltf::Mesh o;
    o.name = me.name ? me.name : "";
    for (uint32_t p = 0; p < me.primitive_count; ++p) {
      const dfio_gltf_primitive &pr = me.primitives[p];
      tinygltf::Primitive op;
      if (pr.position >= 0) op.attributes["POSITION"] = pr.position;
      if (pr.normal >= 0) op.attributes["NORMAL"] = pr.normal;
      if (pr.tangent >= 0) op.attributes["TANGENT"] = pr.tangent;
      for (uint32_t s = 0; s < pr.set_count; ++s) {
        op.attributes["JOINTS_" + std::to_string(s)] = pr.joints[s];
        op.attributes["WEIGHTS_" + std::to_string(s)] = pr.weights[s];
      }
      op.indices = pr.indices;
      op.mode = pr.mode;
      for (uint32_t t = 0; t < pr.target_count; ++t) {
        std::map<std::string, int> tg;
        if (pr.targets[t].position >= 0) tg["POSITION"] = pr.targets[t].position;
        if (pr.targets[t].normal >= 0) tg["NORMAL"] = pr.targets[t].normal;
        if (pr.targets[t].tangent >= 0) tg["TANGENT"] = pr.targets[t].tangent;
        op.targets.push_back(tg);
      }
      o.primitives.push_back(op);
    }
    o.weights.assign(me.weights, me.weights + me.weight_count);
    if (me.target_name_count) {
      tinygltf::Value::Array names;
      for (uint32_t k = 0; k < me.target_name_count; ++k) names.emplace_back(std::string(me.target_names[k]));
      tinygltf::Value::Object extras;
      extras["targetNames"] = tinygltf::Value(names);
      o.extras = tinygltf::Value(extras);
    }
    m.meshes.push_back(o);
  }
  for (uint32_t i = 0; i < d->node_count; ++i) {
    const dfio_gltf_node &n = d->nodes[i];
    tinygltf::Node o;
    o.name = n.name ? n.name : "";
    o.mesh = n.mesh;
    o.skin = n.skin;
    if (n.has_matrix) {
      o.matrix.assign(n.matrix, n.matrix + 16);
    } else {
      if (n.t[0] != 0 || n.t[1] != 0 || n.t[2] != 0) o.translation.assign(n.t, n.t + 3);
      if (n.r[0] != 0 || n.r[1] != 0 || n.r[2] != 0 || n.r[3] != 1) o.rotation.assign(n.r, n.r + 4);
      if (n.s[0] != 1 || n.s[1] != 1 || n.s[2] != 1) o.scale.assign(n.s, n.s + 3);
    }
    o.children.assign(n.children, n.children + n.child_count);
    o.weights.assign(n.weights, n.weights + n.weight_count);
    m.nodes.push_back(o);
  }
  for (uint32_t i = 0; i < d->skin_count; ++i) {
    tinygltf::Skin o;
    o.name = d->skins[i].name ? d->skins[i].name : "";
    o.inverseBindMatrices = d->skins[i].inverse_bind;
    o.skeleton = d->skins[i].skeleton;
    o.joints.assign(d->skins[i].joints, d->skins[i].joints + d->skins[i].joint_count);
    m.skins.push_back(o);
  }
  static const char *interp[] = {"LINEAR", "STEP", "CUBICSPLINE"};
  static const char *paths[] = {"translation", "rotation", "scale", "weights"};
  for (uint32_t i = 0; i < d->animation_count; ++i) {
    const dfio_gltf_animation &a = d->animations[i];
    tinygltf::Animation o;
    o.name = a.name ? a.name : "";
    for (uint32_t s = 0; s < a.sampler_count; ++s) {
      tinygltf::AnimationSampler sm;
      sm.input = a.samplers[s].input;
      sm.output = a.samplers[s].output;
      sm.interpolation = interp[a.samplers[s].interpolation % 3];
      o.samplers.push_back(sm);
    }
    for (uint32_t c = 0; c < a.channel_count; ++c) {
      tinygltf::AnimationChannel ch;
      ch.sampler = a.channels[c].sampler;
      ch.target_node = a.channels[c].node;
      ch.target_path = paths[a.channels[c].path % 4];
      o.channels.push_back(ch);
    }
    m.animations.push_back(o);
  }
  for (uint32_t i = 0; i < d->scene_count; ++i) {
    tinygltf::Scene s;
    s.name = d->scenes[i].name ? d->scenes[i].name : "";
    s.nodes.assign(d->scenes[i].nodes, d->scenes[i].nodes + d->scenes[i].node_count);
    m.scenes.push_back(s);
  }
  m.defaultScene = d->default_scene;
  return m;
}

// The rewrite keeps each image's bytes (undecoded) to embed them again.
bool keep_image_bytes(tinygltf::Image *image, const int, std::string *, std::string *, int, int,
                      const unsigned char *bytes, int size, void *) {
  image->image.assign(bytes, bytes + size);
  image->as_is = true;
  if (image->mimeType.empty()) {  // an external file: its extension says
    std::string ext = image->uri.substr(image->uri.find_last_of('.') + 1);
    for (char &c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (ext == "png") image->mimeType = "image/png";
    else if (ext == "jpg" || ext == "jpeg") image->mimeType = "image/jpeg";
    else if (ext == "webp") image->mimeType = "image/webp";
    else if (ext == "ktx2") image->mimeType = "image/ktx2";
  }
  return true;
}

std::string base64(const std::vector<unsigned char> &in) {
  static const char tab[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  for (size_t i = 0; i < in.size(); i += 3) {
    const unsigned v = static_cast<unsigned>(in[i]) << 16 | (i + 1 < in.size() ? in[i + 1] << 8 : 0) |
                       (i + 2 < in.size() ? in[i + 2] : 0);
    out += tab[v >> 18 & 63];
    out += tab[v >> 12 & 63];
    out += i + 1 < in.size() ? tab[v >> 6 & 63] : '=';
    out += i + 2 < in.size() ? tab[v & 63] : '=';
  }
  return out;
}

bool embed_image(const std::string *, const std::string *, const tinygltf::Image *image, bool, std::string *uri,
                 void *) {
  if (image->bufferView >= 0 || image->image.empty() || image->mimeType.empty()) return false;  // kept as it was
  *uri = "data:" + image->mimeType + ";base64," + base64(image->image);
  return true;
}

// Appends count x 3 floats to buffer 0 as a new accessor (bounds: POSITION).
int append_vec3(tinygltf::Model &m, const float *v, size_t count, bool bounds) {
  if (m.buffers.empty()) m.buffers.emplace_back();
  std::vector<unsigned char> &b = m.buffers[0].data;
  while (b.size() % 4) b.push_back(0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = b.size();
  view.byteLength = 12 * count;
  view.target = TINYGLTF_TARGET_ARRAY_BUFFER;
  const auto *bytes = reinterpret_cast<const unsigned char *>(v);
  b.insert(b.end(), bytes, bytes + 12 * count);
  m.bufferViews.push_back(view);
  tinygltf::Accessor a;
  a.bufferView = static_cast<int>(m.bufferViews.size() - 1);
  a.byteOffset = 0;
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.type = TINYGLTF_TYPE_VEC3;
  a.count = count;
  if (bounds && count) {
    a.minValues.assign(3, INFINITY);
    a.maxValues.assign(3, -INFINITY);
    for (size_t i = 0; i < count; ++i)
      for (int c = 0; c < 3; ++c) {
        a.minValues[c] = std::min(a.minValues[c], static_cast<double>(v[3 * i + c]));
        a.maxValues[c] = std::max(a.maxValues[c], static_cast<double>(v[3 * i + c]));
      }
  }
  m.accessors.push_back(a);
  return static_cast<int>(m.accessors.size() - 1);
}

}  // namespace

namespace {

// Runs fn (returning 0 or -1 with err set), turning exceptions into messages.
template <typename F>
int guarded(char *err, size_t err_size, F &&fn) {
  try {
    return fn();
  } catch (const std::bad_alloc &) {
    set_err(err, err_size, "out of memory");
  } catch (const std::exception &ex) {
    set_err(err, err_size, "%s", ex.what());
  } catch (...) {
    set_err(err, err_size, "unknown exception in tinygltf");
  }
  return -1;
}

// Parses .gltf or .glb (by the magic) with io's callbacks and the
// confinement of fs; false with err set on failure.
bool load_model(tinygltf::TinyGLTF &io, FsState &fs, const void *data, size_t size, tinygltf::Model &m, char *err,
                size_t err_size) {
  if (size > UINT_MAX) {
    set_err(err, err_size, "file of %zu bytes is over tinygltf's 4 GiB limit", size);
    return false;
  }
  io.SetFsCallbacks({fs_exists, fs_expand, fs_read, fs_write, &fs});
  std::string e, w;
  const auto *bytes = static_cast<const unsigned char *>(data);
  const bool glb = size >= 4 && std::memcmp(bytes, "glTF", 4) == 0;
  const bool ok = glb ? io.LoadBinaryFromMemory(&m, &e, &w, bytes, static_cast<unsigned>(size), fs.base)
                      : io.LoadASCIIFromString(&m, &e, &w, static_cast<const char *>(data),
                                               static_cast<unsigned>(size), fs.base);
  if (!ok) {
    if (!fs.refusal.empty()) e = fs.refusal;
    set_err(err, err_size, "%s", trim(e.empty() ? std::string("tinygltf refused the file") : e).c_str());
  }
  return ok;
}

// Serialises m into a malloc'ed *out.
int serialise(tinygltf::TinyGLTF &io, tinygltf::Model &m, int binary, unsigned char **out, size_t *out_size, char *err,
              size_t err_size) {
  std::ostringstream f(std::ios::binary);
  if (!io.WriteGltfSceneToStream(&m, f, !binary, binary != 0)) {
    set_err(err, err_size, "tinygltf could not serialise the document");
    return -1;
  }
  const std::string bytes = f.str();
  *out = static_cast<unsigned char *>(std::malloc(bytes.size() ? bytes.size() : 1));
  if (!*out) throw std::bad_alloc();
  std::memcpy(*out, bytes.data(), bytes.size());
  *out_size = bytes.size();
  return 0;
}

// Points each patch's primitive at its new data (dfio_gltf_rewrite).
int apply_patches(tinygltf::Model &m, const dfio_gltf_patch *patches, size_t patch_count, char *err, size_t err_size) {
  std::map<int, int> owner;                 // mesh -> the node whose patch changed it first
  std::map<std::pair<int, int>, int> copy;  // (mesh, node) -> that node's own copy
  for (size_t i = 0; i < patch_count; ++i) {
    const dfio_gltf_patch &p = patches[i];
    if (p.node < 0 || static_cast<size_t>(p.node) >= m.nodes.size() || m.nodes[p.node].mesh != p.mesh || p.mesh < 0 ||
        static_cast<size_t>(p.mesh) >= m.meshes.size() || p.primitive < 0 ||
        static_cast<size_t>(p.primitive) >= m.meshes[p.mesh].primitives.size()) {
      set_err(err, err_size, "patch %zu (node %d, mesh %d, primitive %d) names nothing in the document", i, p.node,
              p.mesh, p.primitive);
      return -1;
    }
    int mesh = p.mesh;
    auto it = owner.find(mesh);
    if (it == owner.end()) {
      owner[mesh] = p.node;
    } else if (it->second != p.node) {
      auto c = copy.find({mesh, p.node});
      if (c == copy.end()) {
        tinygltf::Mesh dup_mesh = m.meshes[mesh];
        m.meshes.push_back(dup_mesh);
        c = copy.insert({{mesh, p.node}, static_cast<int>(m.meshes.size() - 1)}).first;
      }
      mesh = c->second;
      m.nodes[p.node].mesh = mesh;
    }
    tinygltf::Primitive &prim = m.meshes[mesh].primitives[p.primitive];
    prim.attributes["POSITION"] = append_vec3(m, p.positions, p.count, true);
    if (p.normals) prim.attributes["NORMAL"] = append_vec3(m, p.normals, p.count, false);
    prim.attributes.erase("TANGENT");
  }
  if (!m.buffers.empty()) m.buffers[0].uri.clear();  // embedded (.gltf) or the BIN chunk (.glb)
  return 0;
}

}  // namespace

extern "C" int dfio_gltf_parse(const void *data, size_t size, const char *base_dir, unsigned flags, dfio_gltf *out,
                               char *err, size_t err_size) {
  std::memset(out, 0, sizeof *out);
  out->default_scene = -1;
  const int rc = guarded(err, err_size, [&] {
    FsState fs{base_dir != nullptr, (flags & DFIO_GLTF_ALLOW_OUTSIDE) != 0, base_dir ? base_dir : "", ""};
    tinygltf::TinyGLTF loader;
    loader.SetImageLoader(no_images, nullptr);
    tinygltf::Model model;
    if (!load_model(loader, fs, data, size, model, err, err_size)) return -1;
    convert(model, out);
    return 0;
  });
  if (rc) dfio_gltf_free(out);
  return rc;
}

extern "C" int dfio_gltf_write_memory(const dfio_gltf *doc, int binary, unsigned char **data, size_t *size, char *err,
                                      size_t err_size) {
  *data = nullptr;
  *size = 0;
  return guarded(err, err_size, [&] {
    tinygltf::Model model = to_model(doc);
    tinygltf::TinyGLTF writer;
    return serialise(writer, model, binary, data, size, err, err_size);
  });
}

extern "C" int dfio_gltf_rewrite(const void *data, size_t size, const char *base_dir, unsigned flags,
                                 const dfio_gltf_patch *patches, size_t patch_count, const char *generator,
                                 int binary, unsigned char **out, size_t *out_size, char *err, size_t err_size) {
  *out = nullptr;
  *out_size = 0;
  return guarded(err, err_size, [&] {
    FsState fs{base_dir != nullptr, (flags & DFIO_GLTF_ALLOW_OUTSIDE) != 0, base_dir ? base_dir : "", ""};
    tinygltf::TinyGLTF io;
    io.SetImageLoader(keep_image_bytes, nullptr);
    io.SetImageWriter(embed_image, nullptr);
    tinygltf::Model m;
    if (!load_model(io, fs, data, size, m, err, err_size)) return -1;
    if (apply_patches(m, patches, patch_count, err, err_size)) return -1;
    if (generator) m.asset.generator = generator;
    return serialise(io, m, binary, out, out_size, err, err_size);
  });
}

extern "C" void dfio_gltf_free(dfio_gltf *d) {
  if (!d) return;
  for (uint32_t i = 0; d->buffers && i < d->buffer_count; ++i) std::free(d->buffers[i].data);
  for (uint32_t i = 0; d->meshes && i < d->mesh_count; ++i) {
    dfio_gltf_mesh *me = &d->meshes[i];
    for (uint32_t p = 0; me->primitives && p < me->primitive_count; ++p) std::free(me->primitives[p].targets);
    for (uint32_t k = 0; me->target_names && k < me->target_name_count; ++k) std::free(me->target_names[k]);
    std::free(me->primitives);
    std::free(me->weights);
    std::free(me->target_names);
    std::free(me->name);
  }
  for (uint32_t i = 0; d->nodes && i < d->node_count; ++i) {
    std::free(d->nodes[i].name);
    std::free(d->nodes[i].children);
    std::free(d->nodes[i].weights);
  }
  for (uint32_t i = 0; d->skins && i < d->skin_count; ++i) {
    std::free(d->skins[i].name);
    std::free(d->skins[i].joints);
  }
  for (uint32_t i = 0; d->animations && i < d->animation_count; ++i) {
    std::free(d->animations[i].name);
    std::free(d->animations[i].samplers);
    std::free(d->animations[i].channels);
  }
  for (uint32_t i = 0; d->scenes && i < d->scene_count; ++i) {
    std::free(d->scenes[i].name);
    std::free(d->scenes[i].nodes);
  }
  for (uint32_t i = 0; d->required && i < d->required_count; ++i) std::free(d->required[i]);
  for (uint32_t i = 0; d->used && i < d->used_count; ++i) std::free(d->used[i]);
  std::free(d->required);
  std::free(d->used);
  std::free(d->buffers);
  std::free(d->views);
  std::free(d->accessors);
  std::free(d->meshes);
  std::free(d->nodes);
  std::free(d->skins);
  std::free(d->animations);
  std::free(d->scenes);
  std::free(d->generator);
  std::memset(d, 0, sizeof *d);
  d->default_scene = -1;
}
