// Algorithm 1 restricted to candidate edges (identifier/solver_knn.py), in CSR layout.
//
// Row i of item b holds its candidates j (local ids, int32) with neg_e = -2 y_ij, at entries
// rowptr[b n + i] .. rowptr[b n + i + 1] of col / neg (each undirected edge appears in both
// rows). Padding entries (neg = -inf) contribute nothing, so the torch (B, n, K) table maps onto
// this layout with rowptr = K * arange. Also: the symmetrised CSR built from kNN lists, the
// theta and mean-field dual start of solver_knn / solver_state (per row, on sorted candidate
// distances), and the upper-triangle edge list read-out.
#include <algorithm>
#include <limits>
#include <utility>
#include <vector>

#include "common.h"

namespace sg {
namespace {

template <typename T>
SG_CLONES void table_rowsums(const int64_t* __restrict rowptr, const int32_t* __restrict col,
                             const T* __restrict neg, const T* __restrict om, T* __restrict raw,
                             int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    const T oi = om[i];
    T acc = T(0);
#pragma omp simd reduction(+ : acc)
    for (int64_t e = rowptr[i]; e < rowptr[i + 1]; ++e) acc += relu((oi + om[col[e]]) + neg[e]);
    raw[i] = acc;
  }
}

template <typename T>
void run(const int64_t* rowptr, const int32_t* col, const T* neg, int64_t bsz, int64_t n,
         const T* inv2b, const T* alpha, const T* lip, const T* tol2, int64_t iterations,
         T* om, T* om_used, T* lam, T* lam_prev, T* tau, bool* active, int64_t* iters,
         bool* converged) {
  std::vector<T> raw(n), lam_new(n), om_new(n), q(n);
  for (int64_t b = 0; b < bsz; ++b) {
    Params<T> p(inv2b[b], alpha[b], lip[b], tol2[b]);
    Item<T> it{om + b * n, om_used + b * n, lam + b * n, lam_prev + b * n,
               tau + b,    active + b,      converged + b, iters + b};
    for (int64_t k = 0; k < iterations && *it.active; ++k) {
      table_rowsums(rowptr + b * n, col, neg, it.om, raw.data(), n);
      const T tau_new = next_tau(*it.tau);
      const bool small = dual_step(p, raw.data(), it.om, it.lam, *it.tau, tau_new,
                                   lam_new.data(), om_new.data(), q.data(), n);
      commit(it, lam_new.data(), om_new.data(), tau_new, small, true, n);
    }
  }
}

// Sorted candidate distances y = -neg / 2 of row i into ys (ascending).
template <typename T>
void sorted_row(const int64_t* rowptr, const T* neg, int64_t i, std::vector<T>& ys) {
  ys.clear();
  for (int64_t e = rowptr[i]; e < rowptr[i + 1]; ++e) ys.push_back(T(-0.5) * neg[e]);
  std::sort(ys.begin(), ys.end());
}

// theta_for_degree's interval centre of one row from its k + 1 smallest values ys (ascending);
// false when not finite (the row does not count).
template <typename T>
bool theta_mid(const T* ys, int64_t k, double* mid) {
  const T tiny = std::numeric_limits<T>::min();
  T s_k = T(0);
  for (int64_t t = 0; t < k; ++t) s_k += ys[t];
  const T y_k = ys[k - 1], y_k1 = ys[k], kk = T(k);
  const T lo_arg = y_k1 * (kk * y_k1 - s_k);
  const T log_lo = T(-0.5) * std::log(lo_arg < tiny ? tiny : lo_arg);
  const T hi_arg = y_k * (kk * y_k - s_k);
  const T log_hi = hi_arg > tiny ? T(-0.5) * std::log(hi_arg) : log_lo;
  *mid = double(T(0.5) * (log_lo + log_hi));
  return std::isfinite(log_lo) && std::isfinite(log_hi);
}

// mean_field_init's root on ascending ys[0..len): the first m with root_m <= ys[m]. With
// complete = false (ys is a prefix of the row) a root is only decided before m = len.
template <typename T>
bool mf_root(const T* ys, int64_t len, bool complete, T ab, T big, T* out) {
  T cums = T(0);
  for (int64_t k = 1; k <= len; ++k) {
    cums += std::min(ys[k - 1], big);
    const T kk = T(k);
    const T root = (cums + std::sqrt(cums * cums + (T(4) * kk) * ab)) / (T(2) * kk);
    if (k < len ? root <= ys[k] : complete) {
      *out = root;
      return true;
    }
  }
  return false;
}

// theta over rows; rows come from the sorted kNN distances d2 (n, kp) when k < kp (the row's
// kp smallest candidates are exactly the node's own kNN), else from the CSR. out2 = (sum, count).
template <typename T>
void theta(const int64_t* rowptr, const T* neg, const T* d2, int64_t kp, int64_t n, int64_t k,
           double* out2) {
  const T inf = std::numeric_limits<T>::infinity();
  std::vector<T> ys;
  double sum = 0.0, mid = 0.0;
  int64_t count = 0;
  for (int64_t i = 0; i < n; ++i) {
    const T* row = d2 + i * kp;
    if (d2 == nullptr || k >= kp) {
      sorted_row(rowptr, neg, i, ys);
      while (static_cast<int64_t>(ys.size()) < k + 1) ys.push_back(inf);
      row = ys.data();
    }
    if (theta_mid(row, k, &mid)) {
      sum += mid;
      ++count;
    }
  }
  out2[0] = sum;
  out2[1] = double(count);
}

// mean_field_init per row (from d2's prefix when it decides the root, else the full CSR row).
template <typename T>
void meanfield(const int64_t* rowptr, const T* neg, const T* d2, int64_t kp, int64_t n,
               int64_t width, T ab, T* lam) {
  const T big = std::numeric_limits<T>::max() / (T(4) * T(width));
  std::vector<T> ys;
  for (int64_t i = 0; i < n; ++i) {
    if (d2 != nullptr && mf_root(d2 + i * kp, kp, false, ab, big, lam + i)) continue;
    sorted_row(rowptr, neg, i, ys);
    mf_root(ys.data(), static_cast<int64_t>(ys.size()), true, ab, big, lam + i);
  }
}

// Upper-triangle edges (lo < hi) in original ids, sorted by (lo, hi): row i of the CSR is node
// perm[i] (perm null: the identity). w = relu(om_i + om_j + neg) * inv2b. Original ids are
// visited in order (one row read per node), so the output is written sequentially.
template <typename T>
void edges(const int64_t* rowptr, const int32_t* col, const T* neg, int64_t n, const T* om,
           T inv2b, const int64_t* perm, int64_t base, int64_t* lo, int64_t* hi, T* w) {
  std::vector<int64_t> inv(perm ? n : 0);
  for (int64_t i = 0; perm && i < n; ++i) inv[perm[i]] = i;
  std::vector<std::pair<int64_t, T>> seg;
  int64_t e = 0;
  for (int64_t a = 0; a < n; ++a) {
    const int64_t i = perm ? inv[a] : a;
    seg.clear();
    for (int64_t t = rowptr[i]; t < rowptr[i + 1]; ++t) {
      const int64_t b = perm ? perm[col[t]] : col[t];
      if (b > a) seg.emplace_back(b, relu((om[i] + om[col[t]]) + neg[t]) * inv2b);
    }
    std::sort(seg.begin(), seg.end());
    for (const auto& [b, wt] : seg) {
      lo[e] = base + a;
      hi[e] = base + b;
      w[e++] = wt;
    }
  }
}

template <typename T>
void knn_neg(const T* x, int64_t n, int64_t c, const int64_t* rowptr, const int32_t* col,
             T* neg) {
  for (int64_t i = 0; i < n; ++i) {
    for (int64_t e = rowptr[i]; e < rowptr[i + 1]; ++e) {
      const T* a = x + std::min<int64_t>(i, col[e]) * c;
      const T* b = x + std::max<int64_t>(i, col[e]) * c;
      T s = T(0);
      for (int64_t t = 0; t < c; ++t) s += (a[t] - b[t]) * (a[t] - b[t]);
      neg[e] = -(T(2) * s);
    }
  }
}

}  // namespace
}  // namespace sg

// Symmetrised candidate CSR of kNN lists idx (n, k): row i = unique {idx[i]} U {j : i in idx[j]}
// (own neighbours first, in kNN order, then the others; a stamp array removes duplicates).
// rowptr (n + 1), col (capacity 2 n k). Returns the number of undirected edges.
SG_EXPORT int64_t sg_knn_sym(const int64_t* idx, int64_t n, int64_t k, int64_t* rowptr,
                             int32_t* col) {
  std::vector<int64_t> cnt(n + 1, 0);
  for (int64_t t = 0; t < n * k; ++t) ++cnt[idx[t] + 1];  // reverse entries per row
  for (int64_t i = 0; i < n; ++i) cnt[i + 1] += cnt[i] + k;
  std::vector<int64_t> fill(n);
  for (int64_t i = 0; i < n; ++i) {  // own neighbours first, then room for the reverse ones
    for (int64_t t = 0; t < k; ++t) col[cnt[i] + t] = static_cast<int32_t>(idx[i * k + t]);
    fill[i] = cnt[i] + k;
  }
  for (int64_t t = 0; t < n * k; ++t) col[fill[idx[t]]++] = static_cast<int32_t>(t / k);
  std::vector<int64_t> stamp(n, -1);
  int64_t out = 0, upper = 0;
  rowptr[0] = 0;
  for (int64_t i = 0; i < n; ++i) {
    for (int64_t t = cnt[i]; t < cnt[i + 1]; ++t) {
      const int32_t j = col[t];
      if (stamp[j] == i) continue;
      stamp[j] = i;
      upper += j > i;
      col[out++] = j;  // compacting in place: out <= t always
    }
    rowptr[i + 1] = out;
  }
  return upper;
}

// max over stored entries (i, j) of c_i + c_j, c the row lengths (the Lipschitz bound's numerator).
SG_EXPORT int64_t sg_csr_cmax(const int64_t* rowptr, const int32_t* col, int64_t n) {
  int64_t best = 0;
  for (int64_t i = 0; i < n; ++i) {
    const int64_t ci = rowptr[i + 1] - rowptr[i];
    for (int64_t t = rowptr[i]; t < rowptr[i + 1]; ++t)
      best = std::max(best, ci + rowptr[col[t] + 1] - rowptr[col[t]]);
  }
  return best;
}

#define SG_TABLE(SUF, T)                                                                       \
  SG_EXPORT void sg_table_run_##SUF(const int64_t* rowptr, const int32_t* col, const T* neg,   \
                                    int64_t bsz, int64_t n, const T* inv2b, const T* alpha,    \
                                    const T* lip, const T* tol2, int64_t iterations, T* om,    \
                                    T* om_used, T* lam, T* lam_prev, T* tau, bool* active,     \
                                    int64_t* iters, bool* converged) {                         \
    sg::run<T>(rowptr, col, neg, bsz, n, inv2b, alpha, lip, tol2, iterations, om, om_used,     \
               lam, lam_prev, tau, active, iters, converged);                                  \
  }                                                                                            \
  SG_EXPORT void sg_table_theta_##SUF(const int64_t* rowptr, const T* neg, const T* d2,       \
                                      int64_t kp, int64_t n, int64_t k, double* out2) {        \
    sg::theta<T>(rowptr, neg, d2, kp, n, k, out2);                                             \
  }                                                                                            \
  SG_EXPORT void sg_table_meanfield_##SUF(const int64_t* rowptr, const T* neg, const T* d2,   \
                                          int64_t kp, int64_t n, int64_t width, T ab,         \
                                          T* lam) {                                            \
    sg::meanfield<T>(rowptr, neg, d2, kp, n, width, ab, lam);                                  \
  }                                                                                            \
  SG_EXPORT void sg_table_edges_##SUF(const int64_t* rowptr, const int32_t* col, const T* neg, \
                                      int64_t n, const T* om, T inv2b, const int64_t* perm,    \
                                      int64_t base, int64_t* lo, int64_t* hi, T* w) {          \
    sg::edges<T>(rowptr, col, neg, n, om, inv2b, perm, base, lo, hi, w);                       \
  }                                                                                            \
  SG_EXPORT void sg_knn_neg_##SUF(const T* x, int64_t n, int64_t c, const int64_t* rowptr,     \
                                  const int32_t* col, T* neg) {                                \
    sg::knn_neg<T>(x, n, c, rowptr, col, neg);                                                 \
  }

SG_TABLE(f32, float)
SG_TABLE(f64, double)
