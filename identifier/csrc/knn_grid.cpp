// Exact k nearest neighbours of low-dimensional points (c <= 3) on a uniform grid.
//
// Points are bucketed (counting sort) into cells of side h (about two points per cell). A query
// scans the rings of cells at Chebyshev distance r = 0, 1, 2, ... around its own cell, keeping its
// k best in a sorted array; every point not yet seen is at least r h + gap away (gap: the query's
// distance to its own cell's nearest face), so it stops once its k-th distance is within that.
// Distances are sum_t (x_q,t - x_j,t)^2 in the input dtype, in the order torch computes them, so
// the result equals identifier.knn._brute exactly (ties may order differently).
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "common.h"

namespace sg {
namespace {

template <typename T>
struct Grid {
  int64_t c, dims[3] = {1, 1, 1}, stride[3] = {0, 0, 0};
  double lo[3] = {0, 0, 0}, h = 1.0;
  std::vector<int64_t> start, order;  // cell -> first slot; slot -> point

  int64_t coord(const T* p, int64_t t) const {
    const double v = std::floor((double(p[t]) - lo[t]) / h);
    return std::min<int64_t>(std::max<int64_t>(static_cast<int64_t>(v), 0), dims[t] - 1);
  }
};

template <typename T>
Grid<T> build(const T* x, int64_t n, int64_t c) {
  Grid<T> g;
  g.c = c;
  double hi[3] = {0, 0, 0}, vol = 1.0, span_max = 0.0;
  for (int64_t t = 0; t < c; ++t) {
    g.lo[t] = hi[t] = double(x[t]);
    for (int64_t i = 0; i < n; ++i) {
      g.lo[t] = std::min(g.lo[t], double(x[i * c + t]));
      hi[t] = std::max(hi[t], double(x[i * c + t]));
    }
    span_max = std::max(span_max, hi[t] - g.lo[t]);
  }
  for (int64_t t = 0; t < c; ++t) vol *= std::max(hi[t] - g.lo[t], span_max * 1e-6);
  g.h = std::max(std::pow(2.0 * vol / double(n), 1.0 / double(c)), span_max * 1e-7);
  if (!(g.h > 0.0) || !std::isfinite(g.h)) g.h = 1.0;  // all points equal
  int64_t cells = 1;
  for (int64_t t = 0; t < c; ++t) {
    // at most ~4n cells in total: coarser cells where the points lie on a lower-dimensional set
    while (double(cells) * std::floor((hi[t] - g.lo[t]) / g.h + 1.0) > 4.0 * double(n) + 64.0)
      g.h *= 1.25;
    g.dims[t] = static_cast<int64_t>(std::floor((hi[t] - g.lo[t]) / g.h)) + 1;
    g.stride[t] = cells;
    cells *= g.dims[t];
  }
  std::vector<int64_t> key(n);
  g.start.assign(cells + 1, 0);
  for (int64_t i = 0; i < n; ++i) {
    int64_t kk = 0;
    for (int64_t t = 0; t < c; ++t) kk += g.coord(x + i * c, t) * g.stride[t];
    key[i] = kk;
    ++g.start[kk + 1];
  }
  for (int64_t s = 0; s < cells; ++s) g.start[s + 1] += g.start[s];
  std::vector<int64_t> fill(g.start.begin(), g.start.end() - 1);
  g.order.resize(n);
  for (int64_t i = 0; i < n; ++i) g.order[fill[key[i]]++] = i;
  return g;
}

template <typename T>
inline T sqdist(const T* a, const T* b, int64_t c) {
  T s = T(0);
  for (int64_t t = 0; t < c; ++t) {
    const T d = a[t] - b[t];
    s += d * d;
  }
  return s;
}

// Offer point j at squared distance d to the sorted top-k (ids, ds) holding `have` entries.
template <typename T>
inline void offer(int64_t j, T d, int64_t k, int64_t& have, int64_t* ids, T* ds) {
  if (have == k && !(d < ds[k - 1])) return;
  int64_t s = have < k ? have++ : k - 1;
  while (s > 0 && ds[s - 1] > d) {
    ds[s] = ds[s - 1];
    ids[s] = ids[s - 1];
    --s;
  }
  ds[s] = d;
  ids[s] = j;
}

// Query the point at slot q of xs (the points in cell order); ids are slots.
template <typename T>
void query(const Grid<T>& g, const T* xs, int64_t q, int64_t k, int64_t* ids, T* ds) {
  const int64_t c = g.c;
  const T* p = xs + q * c;
  int64_t cell[3] = {0, 0, 0}, rmax = 0;
  double gap = std::numeric_limits<double>::infinity();
  for (int64_t t = 0; t < c; ++t) {
    cell[t] = g.coord(p, t);
    const double f = (double(p[t]) - g.lo[t]) / g.h - double(cell[t]);
    gap = std::min(gap, std::max(0.0, std::min(f, 1.0 - f)) * g.h);
    rmax = std::max(rmax, std::max(cell[t], g.dims[t] - 1 - cell[t]));
  }
  int64_t have = 0;
  for (int64_t r = 0; r <= rmax; ++r) {
    int64_t a[3], b[3];
    for (int64_t t = 0; t < 3; ++t) {
      a[t] = t < c ? std::max<int64_t>(cell[t] - r, 0) : 0;
      b[t] = t < c ? std::min<int64_t>(cell[t] + r, g.dims[t] - 1) : 0;
    }
    for (int64_t z = a[2]; z <= b[2]; ++z)
      for (int64_t y = a[1]; y <= b[1]; ++y)
        for (int64_t xx = a[0]; xx <= b[0]; ++xx) {
          const int64_t off[3] = {xx - cell[0], y - cell[1], z - cell[2]};
          int64_t cheb = 0;
          for (int64_t t = 0; t < c; ++t) cheb = std::max(cheb, std::abs(off[t]));
          if (cheb != r) continue;  // only the ring's shell
          const int64_t s = xx * g.stride[0] + y * g.stride[1] + z * g.stride[2];
          for (int64_t u = g.start[s]; u < g.start[s + 1]; ++u)
            if (u != q) offer(u, sqdist(p, xs + u * c, c), k, have, ids, ds);
        }
    const double reach = double(r) * g.h + gap;  // every unseen point is at least this far
    if (have == k && double(ds[k - 1]) <= reach * reach * (1.0 - 1e-12)) return;
  }
}

}  // namespace
}  // namespace sg

namespace sg {
namespace {

// Queries in cell order (neighbouring queries share cells in cache); ids mapped back at the end.
template <typename T>
void knn(const T* x, int64_t n, int64_t c, int64_t k, int64_t* ids, T* ds) {
  const auto g = build<T>(x, n, c);
  std::vector<T> xs(n * c);
  for (int64_t u = 0; u < n; ++u)
    for (int64_t t = 0; t < c; ++t) xs[u * c + t] = x[g.order[u] * c + t];
  std::vector<int64_t> slot(k);
  std::vector<T> dbuf(k);
  for (int64_t u = 0; u < n; ++u) {
    const int64_t q = g.order[u];
    query<T>(g, xs.data(), u, k, slot.data(), dbuf.data());
    for (int64_t t = 0; t < k; ++t) ids[q * k + t] = g.order[slot[t]];
    if (ds != nullptr)
      for (int64_t t = 0; t < k; ++t) ds[q * k + t] = dbuf[t];
  }
}

}  // namespace
}  // namespace sg

// ids (n, k) int64 and (optional, may be null) ds (n, k) squared distances, ascending.
// sg_grid_order: the points' order by grid cell (row-major cells), for renumbering.
#define SG_KNN(SUF, T)                                                                       \
  SG_EXPORT void sg_knn_grid_##SUF(const T* x, int64_t n, int64_t c, int64_t k,              \
                                   int64_t* ids, T* ds) {                                    \
    sg::knn<T>(x, n, c, k, ids, ds);                                                         \
  }                                                                                          \
  SG_EXPORT void sg_grid_order_##SUF(const T* x, int64_t n, int64_t c, int64_t* order) {     \
    const auto g = sg::build<T>(x, n, c);                                                    \
    std::copy(g.order.begin(), g.order.end(), order);                                        \
  }

SG_KNN(f32, float)
SG_KNN(f64, double)
