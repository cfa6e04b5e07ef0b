// Peer for bench_solve: ViennaCL's conjugate gradients (OpenCL backend) on a
// CSR matrix written by bench_solve, one right-hand side, a fixed number of
// iterations (unreachable tolerance). Prints the milliseconds per iteration.
//   peer_viennacl MATRIX ITERATIONS
#include <viennacl/compressed_matrix.hpp>
#include <viennacl/linalg/cg.hpp>
#include <viennacl/vector.hpp>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <vector>

int main(int argc, char **argv) {
  if (argc != 3) return 2;
  FILE *f = std::fopen(argv[1], "rb");
  if (!f) return 1;
  uint64_t hdr[2];
  if (std::fread(hdr, 8, 2, f) != 2) return 1;
  std::vector<uint32_t> offs(hdr[0] + 1), cols(hdr[1]);
  std::vector<double> vals(hdr[1]);
  if (std::fread(offs.data(), 4, offs.size(), f) != offs.size() || std::fread(cols.data(), 4, cols.size(), f) != cols.size() ||
      std::fread(vals.data(), 8, vals.size(), f) != vals.size())
    return 1;
  std::fclose(f);
  const size_t n = hdr[0];
  std::vector<float> fv(vals.begin(), vals.end());
  viennacl::compressed_matrix<float> A(n, n);
  A.set(offs.data(), cols.data(), fv.data(), n, n, hdr[1]);
  std::vector<float> hb(n);
  for (size_t i = 0; i < n; ++i) hb[i] = 1.0f + float(i % 7);
  viennacl::vector<float> b(n);
  viennacl::copy(hb, b);
  const int iters = std::atoi(argv[2]);
  viennacl::linalg::cg_tag tag(1e-30, (unsigned)iters);
  viennacl::vector<float> x = viennacl::linalg::solve(A, b, tag); // warm-up: kernel builds
  viennacl::backend::finish();
  viennacl::linalg::cg_tag tag2(1e-30, (unsigned)iters);
  auto t0 = std::chrono::steady_clock::now();
  x = viennacl::linalg::solve(A, b, tag2);
  viennacl::backend::finish();
  double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%.6f\n", ms / double(tag2.iters() ? tag2.iters() : iters));
  return 0;
}
