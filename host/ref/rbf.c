/* Reference RBF evaluation in double. */
#include "rbf.h"

#include <math.h>

double df_ref_rbf_phi(int kernel, int power, double eps, double r) {
  switch (kernel) {
    case 0: return exp(-(eps * r) * (eps * r));
    case 1: return 1.0 / sqrt(1.0 + (eps * r) * (eps * r));
    case 2: return pow(r, power);
    default: return r > 0 ? pow(r, power) * log(r) : 0.0;
  }
}

void df_ref_rbf_eval(int kernel, int power, double eps, int tail, uint32_t dim, uint32_t m, size_t nc,
                     const double *centers, const double *weights, const double *tail_coef, size_t nq,
                     const float *queries, float *out) {
  for (size_t q = 0; q < nq; ++q) {
    const float *x = queries + (size_t)dim * q;
    for (uint32_t o = 0; o < m; ++o) {
      double s = 0;
      for (size_t k = 0; k < nc; ++k) {
        double r2 = 0;
        for (uint32_t d = 0; d < dim; ++d) {
          double t = x[d] - centers[(size_t)dim * k + d];
          r2 += t * t;
        }
        s += weights[(size_t)m * k + o] * df_ref_rbf_phi(kernel, power, eps, sqrt(r2));
      }
      if (tail >= 0) {
        s += tail_coef[o];
        if (tail >= 1)
          for (uint32_t d = 0; d < dim; ++d) s += tail_coef[(size_t)(1 + d) * m + o] * x[d];
      }
      out[(size_t)m * q + o] = (float)s;
    }
  }
}
