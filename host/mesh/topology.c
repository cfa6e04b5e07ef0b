/* Mesh topology from a plain face list (manifold or not): one-rings,
 * edges, boundary, and a report of non-manifold, isolated and degenerate
 * elements. */
#include "core/internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void df_topology_free(df_topology *t) {
  if (!t) return;
  free(t->ring_offsets);
  free(t->ring);
  free(t->edges);
  free(t->boundary);
  memset(t, 0, sizeof *t);
}

typedef struct half {
  uint32_t a, b;  /* a < b */
  uint32_t face;
} half;

static int cmp_half(const void *x, const void *y) {
  const half *p = x, *q = y;
  if (p->a != q->a) return p->a < q->a ? -1 : 1;
  if (p->b != q->b) return p->b < q->b ? -1 : 1;
  return (p->face > q->face) - (p->face < q->face);
}

static uint32_t find(uint32_t *parent, uint32_t x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

static int degenerate(const df_mesh *m, size_t f) {
  uint32_t b = m->face_offsets[f], e = m->face_offsets[f + 1];
  if (e - b < 3) return 1;
  for (uint32_t i = b; i < e; ++i)
    for (uint32_t j = i + 1; j < e; ++j)
      if (m->face_indices[i] == m->face_indices[j]) return 1;
  /* zero area: the polygon's vector area (Newell) vanishes */
  double n[3] = {0, 0, 0}, scale = 0;
  for (uint32_t i = b; i < e; ++i) {
    const float *p = m->positions + 3 * (size_t)m->face_indices[i];
    const float *q = m->positions + 3 * (size_t)m->face_indices[i + 1 < e ? i + 1 : b];
    n[0] += ((double)p[1] - q[1]) * ((double)p[2] + q[2]);
    n[1] += ((double)p[2] - q[2]) * ((double)p[0] + q[0]);
    n[2] += ((double)p[0] - q[0]) * ((double)p[1] + q[1]);
    for (int c = 0; c < 3; ++c) scale = fmax(scale, fabs((double)p[c] - q[c]));
  }
  double area2 = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  return !(area2 > 1e-12 * scale * scale);
}

df_status df_mesh_topology(df_context *ctx, const df_mesh *m, df_topology *t) {
  if (!t) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mesh_topology: out is NULL");
  memset(t, 0, sizeof *t);
  df_status st = df_check_mesh(ctx, "df_mesh_topology", m, 0, 0);
  if (st) return st;
  size_t n = m->vertex_count, nf = m->face_count;
  size_t nh = nf ? m->face_offsets[nf] : 0;
  half *h = malloc(sizeof *h * (nh ? nh : 1));
  t->vertex_count = n;
  t->ring_offsets = calloc(n + 1, sizeof(uint32_t));
  t->boundary = calloc(n ? n : 1, 1);
  uint32_t *incident = calloc(n ? n : 1, sizeof(uint32_t)); /* faces per vertex */
  if (!h || !t->ring_offsets || !t->boundary || !incident) goto oom;
  /* all face edges, undirected, sorted so equal edges are adjacent */
  size_t k = 0;
  for (size_t f = 0; f < nf; ++f) {
    if (degenerate(m, f)) {
      if (t->degenerate_faces++ == 0) t->first_degenerate_face = f;
    }
    uint32_t b = m->face_offsets[f], e = m->face_offsets[f + 1];
    for (uint32_t i = b; i < e; ++i) {
      uint32_t u = m->face_indices[i], v = m->face_indices[i + 1 < e ? i + 1 : b];
      incident[u]++;
      if (u == v) continue;
      h[k].a = u < v ? u : v;
      h[k].b = u < v ? v : u;
      h[k].face = (uint32_t)f;
      k++;
    }
  }
  qsort(h, k, sizeof *h, cmp_half);
  size_t ne = 0;
  for (size_t i = 0; i < k; ++i)
    if (i == 0 || h[i].a != h[i - 1].a || h[i].b != h[i - 1].b) ne++;
  t->edges = malloc(sizeof(uint32_t) * 2 * (ne ? ne : 1));
  if (!t->edges) goto oom;
  t->edge_count = ne;
  size_t e = 0;
  for (size_t i = 0; i < k;) {
    size_t j = i;
    while (j < k && h[j].a == h[i].a && h[j].b == h[i].b) ++j;
    t->edges[2 * e] = h[i].a;
    t->edges[2 * e + 1] = h[i].b;
    size_t faces = 1; /* distinct faces (a degenerate face can hold an edge twice); sorted by face */
    for (size_t x = i + 1; x < j; ++x) faces += h[x].face != h[x - 1].face;
    if (faces == 1) {
      t->boundary_edges++;
      t->boundary[h[i].a] = t->boundary[h[i].b] = 1;
    } else if (faces > 2) {
      if (t->nonmanifold_edges++ == 0) t->first_nonmanifold_edge = e;
    }
    t->ring_offsets[h[i].a + 1]++;
    t->ring_offsets[h[i].b + 1]++;
    e++;
    i = j;
  }
  for (size_t v = 0; v < n; ++v) t->ring_offsets[v + 1] += t->ring_offsets[v];
  t->ring = malloc(sizeof(uint32_t) * (t->ring_offsets[n] ? t->ring_offsets[n] : 1));
  uint32_t *fill = malloc(sizeof(uint32_t) * (n ? n : 1));
  if (!t->ring || !fill) {
    free(fill);
    goto oom;
  }
  memcpy(fill, t->ring_offsets, sizeof(uint32_t) * n);
  for (size_t i = 0; i < ne; ++i) { /* edges are sorted by (a, b): rings come out ascending for a's side */
    uint32_t a = t->edges[2 * i], b = t->edges[2 * i + 1];
    t->ring[fill[a]++] = b;
  }
  for (size_t i = 0; i < ne; ++i) {
    uint32_t a = t->edges[2 * i], b = t->edges[2 * i + 1];
    t->ring[fill[b]++] = a;
  }
  free(fill);
  /* sort each ring ascending (the two passes above interleave) */
  for (size_t v = 0; v < n; ++v) {
    uint32_t *r = t->ring + t->ring_offsets[v];
    size_t len = t->ring_offsets[v + 1] - t->ring_offsets[v];
    for (size_t i = 1; i < len; ++i) {
      uint32_t x = r[i];
      size_t j = i;
      while (j > 0 && r[j - 1] > x) r[j] = r[j - 1], --j;
      r[j] = x;
    }
  }
  /* Non-manifold vertices: the faces around v must form one fan, i.e. be
   * connected through edges incident to v. Union-find over face corners. */
  {
    /* Join, per edge (a, b) shared by faces f and g, the corner of a in f
     * with the corner of a in g (and likewise for b); the corners of v then
     * fall into one group per fan. Corners are face-vertex slots. */
    uint32_t *root_of = malloc(sizeof(uint32_t) * (n ? n : 1));
    uint32_t *fans = calloc(n ? n : 1, sizeof(uint32_t));
    uint32_t *cparent = malloc(sizeof(uint32_t) * (nh ? nh : 1));
    if (!root_of || !fans || !cparent) {
      free(root_of);
      free(fans);
      free(cparent);
      goto oom;
    }
    for (size_t i = 0; i < nh; ++i) cparent[i] = (uint32_t)i;
    /* a vertex repeated within one face (a degenerate face) is one corner */
    for (size_t f = 0; f < nf; ++f)
      for (uint32_t a = m->face_offsets[f]; a < m->face_offsets[f + 1]; ++a)
        for (uint32_t b = a + 1; b < m->face_offsets[f + 1]; ++b)
          if (m->face_indices[a] == m->face_indices[b]) {
            uint32_t ra = find(cparent, a), rb = find(cparent, b);
            if (ra != rb) cparent[ra] = rb;
          }
    for (size_t i = 0; i < k;) {
      size_t j = i;
      while (j < k && h[j].a == h[i].a && h[j].b == h[i].b) ++j;
      for (size_t x = i + 1; x < j; ++x) {
        uint32_t ends[2] = {h[i].a, h[i].b};
        for (int c = 0; c < 2; ++c) {
          uint32_t ca = UINT32_MAX, cb = UINT32_MAX;
          for (uint32_t s = m->face_offsets[h[i].face]; s < m->face_offsets[h[i].face + 1]; ++s)
            if (m->face_indices[s] == ends[c]) ca = s;
          for (uint32_t s = m->face_offsets[h[x].face]; s < m->face_offsets[h[x].face + 1]; ++s)
            if (m->face_indices[s] == ends[c]) cb = s;
          if (ca != UINT32_MAX && cb != UINT32_MAX) {
            uint32_t ra = find(cparent, ca), rb = find(cparent, cb);
            if (ra != rb) cparent[ra] = rb;
          }
        }
      }
      i = j;
    }
    /* count distinct corner groups per vertex */
    for (size_t v = 0; v < n; ++v) root_of[v] = UINT32_MAX;
    for (size_t s = 0; s < nh; ++s) {
      uint32_t v = m->face_indices[s], r = find(cparent, (uint32_t)s);
      if (root_of[v] == UINT32_MAX) {
        root_of[v] = r;
        fans[v] = 1;
      } else if (root_of[v] != r && fans[v] == 1) {
        fans[v] = 2; /* more than one fan; exact count not needed */
      }
    }
    for (size_t v = 0; v < n; ++v) {
      if (incident[v] == 0) {
        if (t->isolated_vertices++ == 0) t->first_isolated_vertex = v;
      } else if (fans[v] > 1) {
        if (t->nonmanifold_vertices++ == 0) t->first_nonmanifold_vertex = v;
      }
    }
    free(cparent);
    free(root_of);
    free(fans);
  }
  free(h);
  free(incident);
  return DF_OK;
oom:
  free(h);
  free(incident);
  df_topology_free(t);
  return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_mesh_topology: out of memory for %zu vertices, %zu faces", n, nf);
}
