// Shared pieces of the native solver kernels (plain C++17, no Python or torch headers).
//
// Every function here mirrors one line of identifier/solver_kernels.py operation for operation
// (same association, same dtype, no fused multiply-add: the library is built with
// -ffp-contract=off), so the native and the torch loops differ only in the summation order of
// the degree row sums.
#pragma once

#include <cmath>
#include <cstdint>

#define SG_EXPORT extern "C" __attribute__((visibility("default")))
// Hot loops get an AVX2 clone picked at load time (glibc ifunc); the default clone is SSE2.
#define SG_CLONES __attribute__((target_clones("avx2", "default")))

namespace sg {

template <typename T>
inline T relu(T x) {
  return x > T(0) ? x : T(0);
}

// u = (v + sqrt(v^2 + 4 alpha L)) / 2 without cancellation for v < 0 (= 2 alpha L / (r - v)).
template <typename T>
inline T prox_u(T v, T r, T a2l) {
  return v > T(0) ? T(0.5) * (v + r) : a2l / (r - v);
}

template <typename T>
inline T next_tau(T t) {
  return T(0.5) * (T(1) + std::sqrt(T(1) + (T(4) * t) * t));
}

// Per-item constants of one Algorithm-1 problem.
template <typename T>
struct Params {
  T inv2b, alpha, lip, tol2, a2l, a4l;
  Params(T c, T a, T l, T t) : inv2b(c), alpha(a), lip(l), tol2(t) {
    a2l = (T(2) * a) * l;
    a4l = (T(4) * a) * l;
  }
};

// Loop variables of one item (pointers into the caller's (B, n) / (B,) buffers).
template <typename T>
struct Item {
  T *om, *om_used, *lam, *lam_prev, *tau;
  bool *active, *converged;
  int64_t* iters;
};

// One dual update from the raw row sums (Algorithm 1 lines 3-6 and the stopping test of
// solver_kernels.update): lam_new, om_new into the scratch buffers; returns whether the relative
// KKT residual sqrt(mean_i (d_i / u_i - 1)^2) is below tol (u_i = alpha / lam_new_i). The
// squared residuals go through q (scratch) so the elementwise loop vectorises; their sum is a
// vectorised (reassociated) reduction in double.
template <typename T>
inline bool dual_step(const Params<T>& p, const T* __restrict raw, const T* __restrict om,
                      const T* __restrict lam, T tau, T tau_new, T* __restrict lam_new,
                      T* __restrict om_new, T* __restrict q, int64_t n) {
  const T mom = (tau - T(1)) / tau_new;
  for (int64_t i = 0; i < n; ++i) {
    const T d = raw[i] * p.inv2b;
    const T v = d - p.lip * om[i];
    const T r = std::sqrt(v * v + p.a4l);
    const T u = prox_u(v, r, p.a2l);
    const T ln = om[i] - (d - u) / p.lip;
    const T e = d / u - T(1);
    q[i] = e * e;
    lam_new[i] = ln;
    om_new[i] = ln + mom * (ln - lam[i]);
  }
  double res = 0.0;
#pragma omp simd reduction(+ : res)
  for (int64_t i = 0; i < n; ++i) res += double(q[i]);
  return res / double(n) < double(p.tol2);
}

// Commit a step computed by dual_step into the item (solver_kernels.update with upd = True).
template <typename T>
inline void commit(Item<T>& it, const T* lam_new, const T* om_new, T tau_new, bool small,
                   bool freeze, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    it.om_used[i] = it.om[i];
    it.lam_prev[i] = it.lam[i];
    it.lam[i] = lam_new[i];
  }
  *it.tau = tau_new;
  *it.iters += 1;
  const bool stop = small && freeze;
  if (small) *it.converged = true;
  if (stop) {
    *it.active = false;
  } else {
    for (int64_t i = 0; i < n; ++i) it.om[i] = om_new[i];
  }
}

}  // namespace sg
