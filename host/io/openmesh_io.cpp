// OpenMesh shim (C++17): OpenMesh's file readers and writers behind a C
// interface. Every exception is caught here.
#include "openmesh_io.h"
#include "shim.h"

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>

#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace IO = OpenMesh::IO;
using Mesh = OpenMesh::PolyMesh_ArrayKernelT<>;
using OpenMesh::EdgeHandle;
using OpenMesh::FaceHandle;
using OpenMesh::HalfedgeHandle;
using OpenMesh::Vec2f;
using OpenMesh::Vec3d;
using OpenMesh::Vec3f;
using OpenMesh::Vec3uc;
using OpenMesh::Vec4f;
using OpenMesh::Vec4uc;
using OpenMesh::VertexHandle;

using dfio::set_err;

// Silences OpenMesh's omerr()/omlog()/omout() during a call: its readers
// and writers print progress and complaints to stderr/stdout, and libdeform
// reports failures in its own messages instead. (Capturing the text is not
// possible leak-free: OpenMesh's mostream::disconnect leaks the wrapper
// that connect allocated.)
class SilenceOpenMesh {
 public:
  SilenceOpenMesh() {
    for (int i = 0; i < 3; ++i) {
      was_enabled_[i] = stream(i).is_enabled();
      stream(i).disable();
    }
  }
  ~SilenceOpenMesh() {
    for (int i = 0; i < 3; ++i) {
      stream(i).flush();
      if (was_enabled_[i]) stream(i).enable();
    }
  }

 private:
  static OpenMesh::mostream &stream(int i) { return i == 0 ? omerr() : i == 1 ? omlog() : omout(); }
  bool was_enabled_[3] = {true, true, true};
};

// Records what a reader delivers, as plain arrays, without building a
// halfedge mesh, so faces a halfedge structure cannot hold (non-manifold
// edges and vertices) are kept for the topology report.
class RawImporter : public IO::BaseImporter {
 public:
  std::vector<float> points, normals;
  std::vector<uint32_t> offsets{0}, indices;
  bool have_normals = false;
  long bad_face = -1;      // first face with an invalid vertex handle
  long bad_face_index = 0; // the handle

  VertexHandle add_vertex(const Vec3f &p) override {
    points.insert(points.end(), {p[0], p[1], p[2]});
    normals.insert(normals.end(), {0.0f, 0.0f, 0.0f});
    return VertexHandle(static_cast<int>(points.size() / 3 - 1));
  }
  VertexHandle add_vertex() override { return add_vertex(Vec3f(0, 0, 0)); }
  HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return HalfedgeHandle(); }
  FaceHandle add_face(const VHandles &vh) override {
    size_t n = points.size() / 3;
    for (const auto &h : vh)
      if (h.idx() < 0 || static_cast<size_t>(h.idx()) >= n) {
        if (bad_face < 0) {
          bad_face = static_cast<long>(offsets.size() - 1);
          bad_face_index = h.idx();
        }
        return FaceHandle();
      }
    for (const auto &h : vh) indices.push_back(static_cast<uint32_t>(h.idx()));
    offsets.push_back(static_cast<uint32_t>(indices.size()));
    return FaceHandle(static_cast<int>(offsets.size() - 2));
  }
  FaceHandle add_face(HalfedgeHandle) override { return FaceHandle(); }
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<Vec2f> &) override {}
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<Vec3f> &) override {}
  void set_face_texindex(FaceHandle, int) override {}
  void set_point(VertexHandle v, const Vec3f &p) override {
    if (valid(v)) std::memcpy(&points[3 * v.idx()], p.data(), 12);
  }
  void set_halfedge(VertexHandle, HalfedgeHandle) override {}
  void set_normal(VertexHandle v, const Vec3f &n) override {
    if (!valid(v)) return;
    std::memcpy(&normals[3 * v.idx()], n.data(), 12);
    have_normals = true;
  }
  void set_normal(VertexHandle v, const Vec3d &n) override { set_normal(v, Vec3f(float(n[0]), float(n[1]), float(n[2]))); }
  void set_color(VertexHandle, const Vec3uc &) override {}
  void set_color(VertexHandle, const Vec4uc &) override {}
  void set_color(VertexHandle, const Vec3f &) override {}
  void set_color(VertexHandle, const Vec4f &) override {}
  void set_texcoord(VertexHandle, const Vec2f &) override {}
  void set_status(VertexHandle, const OpenMesh::Attributes::StatusInfo &) override {}
  void set_next(HalfedgeHandle, HalfedgeHandle) override {}
  void set_face(HalfedgeHandle, FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(HalfedgeHandle, const Vec2f &) override {}
  void set_texcoord(VertexHandle, const Vec3f &) override {}
  void set_texcoord(HalfedgeHandle, const Vec3f &) override {}
  void set_status(HalfedgeHandle, const OpenMesh::Attributes::StatusInfo &) override {}
  void set_color(EdgeHandle, const Vec3uc &) override {}
  void set_color(EdgeHandle, const Vec4uc &) override {}
  void set_color(EdgeHandle, const Vec3f &) override {}
  void set_color(EdgeHandle, const Vec4f &) override {}
  void set_status(EdgeHandle, const OpenMesh::Attributes::StatusInfo &) override {}
  void set_normal(FaceHandle, const Vec3f &) override {}
  void set_normal(FaceHandle, const Vec3d &) override {}
  void set_color(FaceHandle, const Vec3uc &) override {}
  void set_color(FaceHandle, const Vec4uc &) override {}
  void set_color(FaceHandle, const Vec3f &) override {}
  void set_color(FaceHandle, const Vec4f &) override {}
  void set_status(FaceHandle, const OpenMesh::Attributes::StatusInfo &) override {}
  void add_texture_information(int, std::string) override {}
  size_t n_vertices() const override { return points.size() / 3; }
  size_t n_faces() const override { return offsets.size() - 1; }
  size_t n_edges() const override { return 0; }

 private:
  bool valid(VertexHandle v) const { return v.idx() >= 0 && static_cast<size_t>(v.idx()) < points.size() / 3; }
};

template <class T>
T *copy_out(const std::vector<T> &v) {
  T *p = static_cast<T *>(std::malloc(sizeof(T) * (v.empty() ? 1 : v.size())));
  if (p && !v.empty()) std::memcpy(p, v.data(), sizeof(T) * v.size());
  return p;
}

void free_mesh(dfio_mesh *m) {
  std::free(m->positions);
  std::free(m->normals);
  std::free(m->face_offsets);
  std::free(m->face_indices);
  std::memset(m, 0, sizeof *m);
}

// OpenMesh keeps global state (the IOManager singleton, its log streams,
// the PLY reader's per-file fields), so two threads reading at once crashed
// or swapped data: every call into it is serialised here.
std::mutex openmesh_mutex;

// Runs body() under the lock and turns any exception into -1 with a message.
template <class Body>
int guarded(const char *path, char *err, size_t err_size, Body &&body) {
  std::lock_guard<std::mutex> lock(openmesh_mutex);
  try {
    return body();
  } catch (const std::exception &e) {
    set_err(err, err_size, "%s: OpenMesh failed: %s", path, e.what());
  } catch (...) {
    set_err(err, err_size, "%s: OpenMesh failed with an unknown exception", path);
  }
  return -1;
}

}  // namespace

extern "C" int dfio_openmesh_read(const char *path, dfio_mesh *out, char *err, size_t err_size) {
  std::memset(out, 0, sizeof *out);
  int rc = guarded(path, err, err_size, [&]() -> int {
    SilenceOpenMesh quiet;
    RawImporter raw;
    IO::Options opt = IO::Options::VertexNormal;
    if (!IO::IOManager().read(path, raw, opt)) {
      set_err(err, err_size, "%s: OpenMesh could not parse the file", path);
      return -1;
    }
    if (raw.bad_face >= 0) {
      set_err(err, err_size, "%s: face %ld refers to vertex %ld, but the file has %zu vertices", path, raw.bad_face,
              raw.bad_face_index, raw.n_vertices());
      return -1;
    }
    out->vertex_count = raw.n_vertices();
    out->face_count = raw.n_faces();
    out->positions = copy_out(raw.points);
    out->normals = raw.have_normals ? copy_out(raw.normals) : nullptr;
    out->face_offsets = copy_out(raw.offsets);
    out->face_indices = copy_out(raw.indices);
    if (!out->positions || (raw.have_normals && !out->normals) || !out->face_offsets || !out->face_indices) {
      set_err(err, err_size, "%s: out of memory", path);
      return -1;
    }
    return 0;
  });
  if (rc) free_mesh(out);
  return rc;
}

