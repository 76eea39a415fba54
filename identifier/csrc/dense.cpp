// Algorithm 1 on the dense layout: the iteration loop (optionally recording a tape for the
// backward pass), the primal read-out and the reverse-mode pass through the recorded iterations.
//
// Layout: neg = -2Y, (B, n, n) row-major with -inf on the diagonal; per-item scalars (B,);
// loop vectors (B, n). The tape holds, per item and recorded step k, the omega the step used
// and the raw degree row sums at it (B, K, n each): O(K n), never O(K n^2). The backward pass
// recomputes each step's pair mask from neg and the tape's omega.
#include <vector>

#include "common.h"
#include "dense_sweep.h"

namespace sg {
namespace {

template <typename T>
void run_item(const T* neg, int64_t n, const Params<T>& p, int64_t iterations, bool freeze,
              Item<T> it, T* tape_om, T* tape_raw) {
  std::vector<T> raw(n), lam_new(n), om_new(n), q(n);
  for (int64_t k = 0; k < iterations && (*it.active || !freeze); ++k) {
    rowsums<T>(neg, it.om, raw.data(), n);
    if (tape_om != nullptr) {
      for (int64_t i = 0; i < n; ++i) {
        tape_om[k * n + i] = it.om[i];
        tape_raw[k * n + i] = raw[i];
      }
    }
    const T tau_new = next_tau(*it.tau);
    const bool small =
        dual_step(p, raw.data(), it.om, it.lam, *it.tau, tau_new, lam_new.data(), om_new.data(), q.data(), n);
    commit(it, lam_new.data(), om_new.data(), tau_new, small, freeze, n);
  }
}

// Reverse pass of one upper-triangle sweep at omega: for every pair with a positive pre-weight,
// s = gr_i + gr_j is added to gom_i and gom_j and subtracted from gy_ij (the mask is recomputed).
template <typename T>
SG_CLONES void sweep_back(const T* __restrict neg, const T* __restrict om, const T* __restrict gr,
                          T* __restrict gom, T* __restrict gy, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    const T* __restrict row = neg + i * n;
    T* __restrict grow = gy + i * n;
    const T oi = om[i], gi = gr[i];
    T acc = T(0);
#pragma omp simd reduction(+ : acc)
    for (int64_t j = i + 1; j < n; ++j) {
      const T s = ((oi + om[j]) + row[j]) > T(0) ? gi + gr[j] : T(0);
      acc += s;
      gom[j] += s;
      grow[j] -= s;
    }
    gom[i] += acc;
  }
}

// Reverse pass of the read-out W = c relu(om_i + om_j + neg_ij) against gs = G + G^T (upper
// triangle read): initialises gy's upper triangle, adds to gom; returns sum gs_ij relu(pre_ij).
template <typename T>
SG_CLONES T readout_back(const T* __restrict neg, const T* __restrict om, const T* __restrict gs,
                         T c, T* __restrict gom, T* __restrict gy, int64_t n) {
  double gc = 0.0;
  for (int64_t i = 0; i < n; ++i) {
    const T* __restrict row = neg + i * n;
    const T* __restrict g = gs + i * n;
    T* __restrict grow = gy + i * n;
    const T oi = om[i];
    T acc = T(0), gci = T(0);
#pragma omp simd reduction(+ : acc, gci)
    for (int64_t j = i + 1; j < n; ++j) {
      const T pre = (oi + om[j]) + row[j];
      const T s = pre > T(0) ? g[j] : T(0);
      gci += s * relu(pre);
      acc += c * s;
      gom[j] += c * s;
      grow[j] = -(c * s);
    }
    gom[i] += acc;
    gc += double(gci);
  }
  return T(gc);
}

// Backward of one item. counts = recorded steps executed (>= 1); the output read the omega of the
// last one. Returns d/d(inv2b), d/d(alpha), d/d(lip) through gc, ga, gl.
template <typename T>
void back_item(const T* neg, int64_t n, const Params<T>& p, T tau0, int64_t count,
               const T* tape_om, const T* tape_raw, const T* gs, T* gy, T* out3) {
  std::vector<T> gom(n, T(0)), glam(n, T(0)), gnext(n), gr(n), taus(count + 1);
  taus[0] = tau0;
  for (int64_t k = 0; k < count; ++k) taus[k + 1] = next_tau(taus[k]);
  double gc = readout_back(neg, tape_om + (count - 1) * n, gs, p.inv2b, gom.data(), gy, n);
  double ga = 0.0, gl = 0.0;
  const T L = p.lip, c = p.inv2b;
  for (int64_t k = count - 2; k >= 0; --k) {
    const T* om = tape_om + k * n;
    const T* raw = tape_raw + k * n;
    const T m = (taus[k] - T(1)) / taus[k + 1];
    for (int64_t i = 0; i < n; ++i) {
      const T g = glam[i] + (T(1) + m) * gom[i];  // adjoint of lam_{k+1}
      glam[i] = -m * gom[i];                      // adjoint of lam_k (through the momentum)
      const T d = raw[i] * c;
      const T v = d - L * om[i];
      const T r = std::sqrt(v * v + p.a4l);
      const T u = prox_u(v, r, p.a2l);
      const T gu = g / L;
      const T gv = gu * (u / r);
      gl += double(g) * double(d - u) / (double(L) * double(L));
      gl += double(gu) * double(p.alpha) / double(r) - double(gv) * double(om[i]);
      ga += double(gu) * double(L) / double(r);
      const T gd = gv - g / L;
      gc += double(gd) * double(raw[i]);
      gr[i] = c * gd;
      gnext[i] = g - L * gv;
    }
    sweep_back(neg, om, gr.data(), gnext.data(), gy, n);
    gom.swap(gnext);
  }
  out3[0] = T(gc);
  out3[1] = T(ga);
  out3[2] = T(gl);
}

template <typename T>
void run(const T* neg, int64_t bsz, int64_t n, const T* inv2b, const T* alpha, const T* lip,
         const T* tol2, int64_t iterations, int32_t freeze, T* om, T* om_used, T* lam,
         T* lam_prev, T* tau, bool* active, int64_t* iters, bool* converged, T* tape_om,
         T* tape_raw) {
  for (int64_t b = 0; b < bsz; ++b) {
    Params<T> p(inv2b[b], alpha[b], lip[b], tol2[b]);
    Item<T> it{om + b * n, om_used + b * n, lam + b * n, lam_prev + b * n,
               tau + b,    active + b,      converged + b, iters + b};
    const int64_t t = b * iterations * n;
    run_item(neg + b * n * n, n, p, iterations, freeze != 0, it,
             tape_om ? tape_om + t : nullptr, tape_raw ? tape_raw + t : nullptr);
  }
}

template <typename T>
void readout(const T* neg, int64_t bsz, int64_t n, const T* om, const T* inv2b, T* w) {
  for (int64_t b = 0; b < bsz; ++b) {
    const T c = inv2b[b];
    for (int64_t i = 0; i < n; ++i) {
      const T* row = neg + (b * n + i) * n;
      const T* o = om + b * n;
      T* out = w + (b * n + i) * n;
      const T oi = o[i];
      for (int64_t j = 0; j < n; ++j) out[j] = relu((oi + o[j]) + row[j]) * c;
    }
  }
}

template <typename T>
void backward(const T* neg, int64_t bsz, int64_t n, const T* inv2b, const T* alpha, const T* lip,
              const T* tau0, const int64_t* counts, const T* tape_om, const T* tape_raw,
              int64_t tape_len, const T* gs, T* gy, T* grads) {
  for (int64_t b = 0; b < bsz; ++b) {
    Params<T> p(inv2b[b], alpha[b], lip[b], T(0));
    const int64_t t = b * tape_len * n;
    T* g = gy + b * n * n;
    back_item(neg + b * n * n, n, p, tau0[b], counts[b], tape_om + t, tape_raw + t,
              gs + b * n * n, g, grads + 3 * b);
    for (int64_t i = 0; i < n; ++i) {  // mirror the upper triangle, zero diagonal
      g[i * n + i] = T(0);
      for (int64_t j = i + 1; j < n; ++j) g[j * n + i] = g[i * n + j];
    }
  }
}

}  // namespace
}  // namespace sg

#define SG_DENSE(SUF, T)                                                                        \
  SG_EXPORT void sg_dense_run_##SUF(const T* neg, int64_t bsz, int64_t n, const T* inv2b,       \
                                    const T* alpha, const T* lip, const T* tol2,                \
                                    int64_t iterations, int32_t freeze, T* om, T* om_used,      \
                                    T* lam, T* lam_prev, T* tau, bool* active, int64_t* iters,  \
                                    bool* converged, T* tape_om, T* tape_raw) {                 \
    sg::run<T>(neg, bsz, n, inv2b, alpha, lip, tol2, iterations, freeze, om, om_used, lam,      \
               lam_prev, tau, active, iters, converged, tape_om, tape_raw);                     \
  }                                                                                             \
  SG_EXPORT void sg_dense_readout_##SUF(const T* neg, int64_t bsz, int64_t n, const T* om,      \
                                        const T* inv2b, T* w) {                                 \
    sg::readout<T>(neg, bsz, n, om, inv2b, w);                                                  \
  }                                                                                             \
  SG_EXPORT void sg_dense_backward_##SUF(const T* neg, int64_t bsz, int64_t n, const T* inv2b,  \
                                         const T* alpha, const T* lip, const T* tau0,           \
                                         const int64_t* counts, const T* tape_om,               \
                                         const T* tape_raw, int64_t tape_len, const T* gs,      \
                                         T* gy, T* grads) {                                     \
    sg::backward<T>(neg, bsz, n, inv2b, alpha, lip, tau0, counts, tape_om, tape_raw, tape_len,  \
                    gs, gy, grads);                                                             \
  }

SG_DENSE(f32, float)
SG_DENSE(f64, double)
