// Squared Euclidean distances between the rows of x and their gradient (identifier.edges).
//
// y_ij = sum_t (x_it - x_jt)^2 from differences (exact at any scale, zero diagonal, symmetric
// bit for bit: each pair is computed once and written to both halves). The reverse pass gives
// gx_i = 2 sum_j (x_i - x_j)(g_ij + g_ji). x: (B, n, D) row-major; y, g: (B, n, n).
#include <cmath>

#include "common.h"

namespace sg {
namespace {

template <typename T>
SG_CLONES void pairwise(const T* __restrict x, int64_t bsz, int64_t n, int64_t d, T* __restrict y) {
  for (int64_t b = 0; b < bsz; ++b) {
    const T* xb = x + b * n * d;
    T* yb = y + b * n * n;
    for (int64_t i = 0; i < n; ++i) {
      yb[i * n + i] = T(0);
      const T* xi = xb + i * d;
      for (int64_t j = i + 1; j < n; ++j) {
        const T* xj = xb + j * d;
        T s = T(0);
#pragma omp simd reduction(+ : s)
        for (int64_t t = 0; t < d; ++t) s += (xi[t] - xj[t]) * (xi[t] - xj[t]);
        yb[i * n + j] = s;
        yb[j * n + i] = s;
      }
    }
  }
}

template <typename T>
SG_CLONES void pairwise_back(const T* __restrict x, const T* __restrict g, int64_t bsz, int64_t n,
                             int64_t d, T* __restrict gx) {
  for (int64_t b = 0; b < bsz; ++b) {
    const T* xb = x + b * n * d;
    const T* gb = g + b * n * n;
    T* out = gx + b * n * d;
    for (int64_t t = 0; t < n * d; ++t) out[t] = T(0);
    for (int64_t i = 0; i < n; ++i) {
      const T* xi = xb + i * d;
      T* oi = out + i * d;
      for (int64_t j = i + 1; j < n; ++j) {
        const T* xj = xb + j * d;
        T* oj = out + j * d;
        const T c = T(2) * (gb[i * n + j] + gb[j * n + i]);
#pragma omp simd
        for (int64_t t = 0; t < d; ++t) {
          const T v = c * (xi[t] - xj[t]);
          oi[t] += v;
          oj[t] -= v;
        }
      }
    }
  }
}

}  // namespace
}  // namespace sg

#define SG_PAIRWISE(SUF, T)                                                                      \
  SG_EXPORT void sg_pairwise_##SUF(const T* x, int64_t bsz, int64_t n, int64_t d, T* y) {        \
    sg::pairwise<T>(x, bsz, n, d, y);                                                            \
  }                                                                                              \
  SG_EXPORT void sg_pairwise_back_##SUF(const T* x, const T* g, int64_t bsz, int64_t n,          \
                                        int64_t d, T* gx) {                                      \
    sg::pairwise_back<T>(x, g, bsz, n, d, gx);                                                   \
  }

SG_PAIRWISE(f32, float)
SG_PAIRWISE(f64, double)

// Validation statistics of a (B, n, n) distance matrix in one pass: out = (number of non-finite
// entries, minimum, max |y|, max |y_ij - y_ji|) over finite entries; and, when neg is not null,
// neg = -(y + y^T) with -inf on the diagonal (the dense solver's layout).
template <typename T>
static void dense_stats(const T* y, int64_t bsz, int64_t n, T* neg, double* out) {
  int64_t bad = 0;
  double low = INFINITY, big = 0.0, asym = 0.0;
  for (int64_t b = 0; b < bsz; ++b) {
    const T* yb = y + b * n * n;
    T* nb = neg ? neg + b * n * n : nullptr;
    for (int64_t i = 0; i < n; ++i) {
      for (int64_t j = i; j < n; ++j) {
        const T u = yb[i * n + j], v = yb[j * n + i];
        if (!std::isfinite(u) || !std::isfinite(v)) {
          bad += (!std::isfinite(u)) + (i != j && !std::isfinite(v));
          continue;
        }
        low = std::fmin(low, std::fmin(double(u), double(v)));
        big = std::fmax(big, std::fmax(std::fabs(double(u)), std::fabs(double(v))));
        asym = std::fmax(asym, std::fabs(double(u) - double(v)));
        if (nb) {
          const T s = i == j ? -INFINITY : -(u + v);
          nb[i * n + j] = s;
          nb[j * n + i] = s;
        }
      }
    }
  }
  out[0] = double(bad);
  out[1] = low;
  out[2] = big;
  out[3] = asym;
}

SG_EXPORT void sg_dense_stats_f32(const float* y, int64_t bsz, int64_t n, float* neg, double* out) {
  dense_stats<float>(y, bsz, n, neg, out);
}
SG_EXPORT void sg_dense_stats_f64(const double* y, int64_t bsz, int64_t n, double* neg,
                                  double* out) {
  dense_stats<double>(y, bsz, n, neg, out);
}
