/* Cage coordinates. mvc3_weights: 3D mean value coordinates (Ju, Schaefer
 * & Warren 2005, their robust evaluation, as host/ref/cage.c) of one point
 * per work-item over every cage face, written as a row of nc weights.
 * cage_apply: x = sum_j w_j c_j, one point per work-item, the deformed cage
 * as float4 (the same for every work-item: cached). */

#pragma OPENCL EXTENSION cl_khr_fp64 : enable

/* Lanes of the face loop: FL faces at a time in double8 (PoCL does not
 * vectorise across work-items, and the per-point scatter into the weights
 * row would stop it anyway; the face loop is uniform across points). */
#define FL 8

/* In double (the host computes the weights itself on devices without
 * doubles: in float this formula lost half the digits, 1e-3 of the cage's
 * size on PoCL). The same formula as the paper and host/ref/cage.c,
 * rewritten for the device: the angles by atan2 (asin(l / 2) loses digits
 * near pi), sines and cosines from the same cross and dot products, s_i
 * from det[u1 u2 u3] instead of sqrt(1 - c_i^2): 3 atan2 and 1 sincos per
 * face where the paper's form takes 3 asin and 15 sines (docs/perf.md). */
__kernel void mvc3_weights(uint n, uint nc, uint nf, double eps, __global const float4 *restrict pts,
                           __global const float4 *restrict cage, __global const uint4 *restrict tris,
                           __global float *restrict w) {
  const uint p = get_global_id(0);
  if (p >= n) return;
  const double3 x = convert_double3(pts[p].xyz);
  __global float *row = w + (size_t)p * nc;
  double scale = 0;
  for (uint j = 0; j < nc; ++j) {
    row[j] = 0.0f;
    const double3 s = fabs(convert_double3(cage[j].xyz) - x);
    scale = fmax(scale, fmax(s.x, fmax(s.y, s.z)));
  }
  for (uint j = 0; j < nc; ++j)
    if (length(convert_double3(cage[j].xyz) - x) <= eps * scale) { /* at a cage vertex: Lagrange */
      row[j] = 1.0f;
      return;
    }
  double sum = 0;
  for (uint f0 = 0; f0 < nf; f0 += FL) {
    uint id[3][FL];
    double t[3][3][FL]; /* corner, coordinate, lane */
    for (uint l = 0; l < FL; ++l) {
      const uint4 tr = tris[min(f0 + l, nf - 1u)];
      id[0][l] = tr.x, id[1][l] = tr.y, id[2][l] = tr.z;
      for (int i = 0; i < 3; ++i) {
        const double3 e = convert_double3(cage[id[i][l]].xyz) - x;
        t[i][0][l] = e.x, t[i][1][l] = e.y, t[i][2][l] = e.z;
      }
    }
    double8 ux[3], uy[3], uz[3], d[3];
    for (int i = 0; i < 3; ++i) {
      const double8 ex = vload8(0, t[i][0]), ey = vload8(0, t[i][1]), ez = vload8(0, t[i][2]);
      d[i] = sqrt(ex * ex + ey * ey + ez * ez);
      ux[i] = ex / d[i], uy[i] = ey / d[i], uz[i] = ez / d[i];
    }
    double8 th[3], sn[3], cs[3], h = 0;
    for (int i = 0; i < 3; ++i) {
      const int a = (i + 1) % 3, b = (i + 2) % 3;
      const double8 cx = uy[a] * uz[b] - uz[a] * uy[b], cy = uz[a] * ux[b] - ux[a] * uz[b], cz = ux[a] * uy[b] - uy[a] * ux[b];
      sn[i] = sqrt(cx * cx + cy * cy + cz * cz), cs[i] = ux[a] * ux[b] + uy[a] * uy[b] + uz[a] * uz[b];
      th[i] = atan2(sn[i], cs[i]);
      h += th[i] * 0.5;
    }
    const double8 deficit = M_PI - h;
    double dv[FL];
    vstore8(deficit, 0, dv);
    for (uint l = 0; l < FL && f0 + l < nf; ++l)
      if (dv[l] < eps) { /* on this face: its barycentric coordinates (the scalar path) */
        for (uint j = 0; j < nc; ++j) row[j] = 0.0f;
        double b[3], bs = 0;
        for (int i = 0; i < 3; ++i) {
          const double3 e0 = (double3)(t[(i + 1) % 3][0][l], t[(i + 1) % 3][1][l], t[(i + 1) % 3][2][l]),
                        e1 = (double3)(t[(i + 2) % 3][0][l], t[(i + 2) % 3][1][l], t[(i + 2) % 3][2][l]);
          b[i] = length(cross(e0, e1)) / (length(e0) * length(e1)) * length(e0) * length(e1), bs += b[i];
        }
        for (int i = 0; i < 3; ++i) row[id[i][l]] = (float)(b[i] / bs);
        return;
      }
    double8 ch;
    const double8 sh = sincos(h, &ch);
    const double8 det = ux[0] * (uy[1] * uz[2] - uz[1] * uy[2]) - uy[0] * (ux[1] * uz[2] - uz[1] * ux[2]) +
                        uz[0] * (ux[1] * uy[2] - uy[1] * ux[2]);
    double8 c[3], s[3];
    long8 skip = (long8)(0);
    for (int i = 0; i < 3; ++i) {
      const double8 sab = sn[(i + 1) % 3] * sn[(i + 2) % 3];
      c[i] = 2 * sh * (sh * cs[i] - ch * sn[i]) / sab - 1; /* sin(h - theta_i) expanded */
      s[i] = det / sab;                                     /* sign(det) sqrt(1 - c_i^2), without the cancellation */
      skip |= fabs(s[i]) <= eps;                            /* in the face's plane, outside it */
    }
    double wv[3][FL];
    for (int i = 0; i < 3; ++i) {
      const int a = (i + 1) % 3, b = (i + 2) % 3;
      const double8 wi = (th[i] - c[a] * th[b] - c[b] * th[a]) / (d[i] * sn[a] * s[b]);
      vstore8(select(wi, (double8)(0), skip), 0, wv[i]);
    }
    for (uint l = 0; l < FL && f0 + l < nf; ++l)
      for (int i = 0; i < 3; ++i) row[id[i][l]] += (float)wv[i][l], sum += wv[i][l];
  }
  const double inv = 1 / sum;
  for (uint j = 0; j < nc; ++j) row[j] = (float)(row[j] * inv);
}

/* x = sum_j w_j c_j for one point per work-item, eight weights at a time:
 * the row is read as float8 (contiguous) against the deformed cage in
 * structure-of-arrays form (cxyz: the nc x's, then the y's, then the
 * z's), three float8 FMAs per eight weights, then one horizontal sum. PoCL does not vectorise across work-items; this is its SIMD. */
__kernel void cage_apply(uint n, uint nc, __global const float *restrict w, __global const float *restrict cxyz,
                         __global const float *restrict rest, uint keep_z, __global float *restrict out) {
  const uint p = get_global_id(0);
  if (p >= n) return;
  __global const float *cx = cxyz, *cy = cxyz + nc, *cz = cxyz + 2 * nc;
  __global const float *row = w + (size_t)p * nc;
  float8 ax = 0.0f, ay = 0.0f, az = 0.0f;
  uint j = 0;
  for (; j + 8 <= nc; j += 8) {
    const float8 wj = vload8(0, row + j);
    ax = fma(wj, vload8(0, cx + j), ax), ay = fma(wj, vload8(0, cy + j), ay), az = fma(wj, vload8(0, cz + j), az);
  }
  float x = 0.0f, y = 0.0f, z = 0.0f;
  for (; j < nc; ++j) x = fma(row[j], cx[j], x), y = fma(row[j], cy[j], y), z = fma(row[j], cz[j], z);
  const float4 hx = ax.lo + ax.hi, hy = ay.lo + ay.hi, hz = az.lo + az.hi;
  x += (hx.x + hx.y) + (hx.z + hx.w), y += (hy.x + hy.y) + (hy.z + hy.w), z += (hz.x + hz.y) + (hz.z + hz.w);
  if (keep_z) z = rest[3 * (size_t)p + 2];
  vstore3((float3)(x, y, z), p, out);
}

/* The same product over each point's K kept weights (max_influences):
 * idx / val are n x K, padded with weight 0. */
__kernel void cage_apply_sparse(uint n, uint K, uint nc, __global const uint *restrict idx,
                                __global const float *restrict val, __global const float *restrict cxyz,
                                __global const float *restrict rest, uint keep_z, __global float *restrict out) {
  const uint p = get_global_id(0);
  if (p >= n) return;
  float x = 0.0f, y = 0.0f, z = 0.0f;
  for (uint k = 0; k < K; ++k) {
    const uint j = idx[(size_t)p * K + k];
    const float w = val[(size_t)p * K + k];
    x = fma(w, cxyz[j], x), y = fma(w, cxyz[nc + j], y), z = fma(w, cxyz[2 * nc + j], z);
  }
  if (keep_z) z = rest[3 * (size_t)p + 2];
  vstore3((float3)(x, y, z), p, out);
}

/* Green coordinates (host/ref/cage.c has the derivation): per face t with
 * outward unit normal n, q_l = v_l - x, h = q_0 . n, the solid angle
 * Omega and the edge integrals l_e, psi_t = (sum_e (m_e . q_a) l_e -
 * h Omega) / 4 pi and phi_i += the coordinates of h (Omega n - sum_e m_e
 * l_e) / 4 pi in the basis (q_0, q_1, q_2). Rows of nc + nf: phi, then
 * psi. In double, one point per work-item. */
__kernel void green3_weights(uint n, uint nc, uint nf, double eps, __global const float4 *restrict pts,
                             __global const float4 *restrict cage, __global const uint4 *restrict tris,
                             __global float *restrict w) {
  const uint p = get_global_id(0);
  if (p >= n) return;
  (void)eps;
  const double3 x = convert_double3(pts[p].xyz);
  __global float *row = w + (size_t)p * (nc + nf);
  for (uint j = 0; j < nc; ++j) row[j] = 0.0f;
  for (uint f = 0; f < nf; ++f) {
    const uint4 t = tris[f];
    const uint idx[3] = {t.x, t.y, t.z};
    double3 q[3];
    double r[3];
    for (int l = 0; l < 3; ++l) q[l] = convert_double3(cage[idx[l]].xyz) - x, r[l] = length(q[l]);
    const double3 nrm = normalize(cross(q[1] - q[0], q[2] - q[0]));
    const double h = dot(q[0], nrm);
    const double omega = 2 * atan2(dot(q[0], cross(q[1], q[2])),
                                   r[0] * r[1] * r[2] + dot(q[0], q[1]) * r[2] + dot(q[0], q[2]) * r[1] + dot(q[1], q[2]) * r[0]);
    double3 edge_sum = (double3)(0);
    double scalar = 0;
    for (int l = 0; l < 3; ++l) {
      const int k = (l + 1) % 3;
      const double3 e = q[k] - q[l], m = normalize(cross(e, nrm));
      const double L = length(e), le = log((r[l] + r[k] + L) / (r[l] + r[k] - L));
      edge_sum += m * le, scalar += dot(m, q[l]) * le;
    }
    row[nc + f] = (float)((scalar - h * omega) / (4 * M_PI));
    if (h == 0) continue; /* x in the face's plane: no double-layer part */
    const double3 hw = h / (4 * M_PI) * (omega * nrm - edge_sum);
    for (int l = 0; l < 3; ++l) {
      const double3 N = cross(q[(l + 1) % 3], q[(l + 2) % 3]);
      row[idx[l]] += (float)(dot(N, hw) / dot(N, q[l]));
    }
  }
}

/* Vertex i's unnormalised 2D weight at x: mean value (P < 0: Hormann &
 * Floater's signed tan(a/2) = det / (r r' + dot)) or the Floater-Hormann-Kos
 * family (P = 0 Wachspress, P = 2 discrete harmonic). */
inline double weight2(int P, __global const double2 *poly, uint nc, uint i, double2 x) {
  const uint h = (i + nc - 1) % nc, j = (i + 1) % nc;
  const double2 sh = poly[h] - x, si = poly[i] - x, sj = poly[j] - x;
  const double rh = length(sh), ri = length(si), rj = length(sj);
  const double Ah = 0.5 * (sh.x * si.y - sh.y * si.x), Ai = 0.5 * (si.x * sj.y - si.y * sj.x);
  if (P < 0) return (2 * Ah / (rh * ri + dot(sh, si)) + 2 * Ai / (ri * rj + dot(si, sj))) / ri;
  const double B = 0.5 * (sh.x * sj.y - sh.y * sj.x);
  return (pown(rj, P) * Ah - pown(ri, P) * B + pown(rh, P) * Ai) / (Ah * Ai);
}

/* 2D coordinates of a polygon (poly: nc x 2 in the polygon's order, as
 * host/ref/cage.c): at a vertex the Lagrange weights, on an edge its linear
 * interpolation (tolerance 1e-12 of the extent), else weight2 normalised.
 * Writes the row in polygon order (the host maps it to the mesh's vertex
 * numbers) and the weights' sum in sum[p] (0 or non-finite: a pole,
 * refused by the host). */
__kernel void cage2_weights(uint n, uint nc, int P, __global const float4 *restrict pts,
                            __global const double2 *restrict poly, __global float *restrict w,
                            __global double *restrict sum) {
  const uint p = get_global_id(0);
  if (p >= n) return;
  const double2 x = convert_double2(pts[p].xy);
  __global float *row = w + (size_t)p * nc;
  double scale = 0;
  for (uint i = 0; i < nc; ++i) {
    row[i] = 0.0f;
    const double2 d = fabs(poly[i] - x);
    scale = fmax(scale, fmax(d.x, d.y));
  }
  for (uint i = 0; i < nc; ++i)
    if (length(poly[i] - x) <= 1e-12 * scale) {
      row[i] = 1.0f, sum[p] = 1;
      return;
    }
  for (uint i = 0; i < nc; ++i) {
    const uint j = (i + 1) % nc;
    const double2 a = poly[i] - x, b = poly[j] - x;
    const double ra = length(a), rb = length(b), det = a.x * b.y - a.y * b.x;
    if (fabs(det) <= 1e-12 * ra * rb && dot(a, b) < 0) {
      row[i] = (float)(rb / (ra + rb)), row[j] = (float)(ra / (ra + rb)), sum[p] = 1;
      return;
    }
  }
  double s = 0;
  for (uint i = 0; i < nc; ++i) s += weight2(P, poly, nc, i, x);
  sum[p] = s;
  /* evaluated again rather than stored: a float row divided afterwards
   * would round before the normalisation */
  for (uint i = 0; i < nc; ++i) row[i] = (float)(weight2(P, poly, nc, i, x) / s);
}
