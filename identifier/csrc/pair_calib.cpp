// The pairwise calibration phi(w, y) of identifier.model.PairwiseCalibration on the pairs i < j
// and its reverse pass (identifier/pair_calibration.py).
//
// Per pair: u = log(max(w, 0) + eps), v = log(max(y, tiny)),
//   h1 = tanh(W1 [u, v] + b1), h2 = tanh(W2 h1 + b2), z = a u + c + W3 h2 + b3,
//   s = sigmoid(z), written to (i, j) and (j, i); the diagonal is 0.
// W1: (h, 2), W2: (h, h), W3: (1, h) row-major, as nn.Linear stores them. The forward saves
// (u, v), h1, h2 and s per pair (P = B n(n-1)/2 rows) for the reverse pass, which takes the
// upstream (B, n, n) gradient g, uses g_ij + g_ji per pair, returns half of each pair's input
// gradient at (i, j) and half at (j, i), and accumulates the parameter gradients.
// float32 uses a vectorisable tanh (Cephes' polynomial below 0.625, 1 - 2 / (e^{2|x|} + 1)
// above, e^x by range reduction and a degree-6 polynomial: within a few ulp of tanhf);
// float64 calls std::tanh.
#include <cmath>
#include <cstdint>
#include <limits>

#include "common.h"

namespace sg {
namespace {

constexpr int64_t kMaxHidden = 64;

// max(x, low) that keeps NaN (as torch.clamp_min), unlike std::fmax.
template <typename T>
inline T clamp_min(T x, T low) {
  return x < low ? low : x;
}

// e^x for 0 <= x <= 20 (the only arguments tanh_fast gives it): x = k ln 2 + r, |r| <= ln 2 / 2,
// Cephes' degree-6 polynomial for e^r, 2^k from the exponent bits. Branch-free, so it vectorises.
inline float exp_poly(float x) {
  const int32_t ki = static_cast<int32_t>(x * 1.44269504088896341f + 0.5f);  // round, x >= 0
  const float k = static_cast<float>(ki);
  const float r = (x - k * 0.693359375f) - k * -2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = (p * r) * r + r + 1.0f;
  return p * __builtin_bit_cast(float, (ki + 127) << 23);
}

// c ? a : b by bit masks (GCC vectorises this where it keeps a ?: on floats as a branch).
inline float select(bool c, float a, float b) {
  const int32_t m = -static_cast<int32_t>(c);
  const int32_t bits = (m & __builtin_bit_cast(int32_t, a)) | (~m & __builtin_bit_cast(int32_t, b));
  return __builtin_bit_cast(float, bits);
}

// tanh for float32: Cephes' odd polynomial below |x| = 0.625, 1 - 2 / (e^{2|x|} + 1) above
// (|x| capped at 10, where tanh is 1 in float32; NaN stays NaN). Both are computed and one is
// selected.
inline float tanh_fast(float x) {
  const float ax = std::fabs(x);
  const float z = x * x;
  float small = -5.70498872745e-3f;
  small = small * z + 2.06390887954e-2f;
  small = small * z - 5.37397155531e-2f;
  small = small * z + 1.33314422036e-1f;
  small = small * z - 3.33332819422e-1f;
  small = (small * z) * x + x;
  const float capped = select(ax >= 10.0f, 10.0f, ax);
  const float big = std::copysign(1.0f - 2.0f / (exp_poly(2.0f * capped) + 1.0f), x);
  return select(ax < 0.625f, small, big);
}

template <typename T>
inline void tanh_row(T* a, int64_t h) {
  if constexpr (sizeof(T) == 4) {
#pragma omp simd
    for (int64_t k = 0; k < h; ++k) a[k] = tanh_fast(a[k]);
  } else {
    for (int64_t k = 0; k < h; ++k) a[k] = std::tanh(a[k]);
  }
}

// Parameters of the map, as pointers into the caller's tensors.
template <typename T>
struct Net {
  const T *w1, *b1, *w2, *b2, *w3, *b3, *slope, *bias;
  int64_t h;
};

// HC > 0: the hidden width as a compile-time constant (the default 16), so the layer loops
// unroll and their accumulators stay in registers; HC = 0: p.h at run time.
template <typename T, int64_t HC>
SG_CLONES void forward(const T* w, const T* y, int64_t bsz, int64_t n, T eps, Net<T> p, T* out,
                       T* uv, T* h1, T* h2, T* s) {
  const int64_t h = HC > 0 ? HC : p.h;
  T w2t[kMaxHidden * kMaxHidden];  // W2 transposed: a2 += W2[:, k] h1[k] runs along rows
  T w1u[kMaxHidden], w1v[kMaxHidden];  // W1's columns
  for (int64_t o = 0; o < h; ++o) {
    w1u[o] = p.w1[2 * o];
    w1v[o] = p.w1[2 * o + 1];
    for (int64_t k = 0; k < h; ++k) w2t[k * h + o] = p.w2[o * h + k];
  }
  const T tiny = std::numeric_limits<T>::min();
  int64_t row = 0;
  for (int64_t b = 0; b < bsz; ++b) {
    const T* wb = w + b * n * n;
    const T* yb = y + b * n * n;
    T* ob = out + b * n * n;
    for (int64_t i = 0; i < n; ++i) {
      ob[i * n + i] = T(0);
      for (int64_t j = i + 1; j < n; ++j, ++row) {
        const T u = std::log(clamp_min(wb[i * n + j], T(0)) + eps);
        const T v = std::log(clamp_min(yb[i * n + j], tiny));
        T a1[kMaxHidden], a2[kMaxHidden];
#pragma omp simd
        for (int64_t o = 0; o < h; ++o) a1[o] = (w1u[o] * u + w1v[o] * v) + p.b1[o];
        tanh_row(a1, h);
        for (int64_t o = 0; o < h; ++o) a2[o] = p.b2[o];
        for (int64_t k = 0; k < h; ++k) {
          const T hk = a1[k];
#pragma omp simd
          for (int64_t o = 0; o < h; ++o) a2[o] += w2t[k * h + o] * hk;
        }
        tanh_row(a2, h);
        for (int64_t o = 0; o < h; ++o) {
          h1[row * h + o] = a1[o];
          h2[row * h + o] = a2[o];
        }
        T o3 = T(0);
#pragma omp simd reduction(+ : o3)
        for (int64_t k = 0; k < h; ++k) o3 += p.w3[k] * a2[k];
        const T z = (p.slope[0] * u + p.bias[0]) + (o3 + p.b3[0]);
        const T sig = T(1) / (T(1) + std::exp(-z));
        uv[2 * row] = u;
        uv[2 * row + 1] = v;
        s[row] = sig;
        ob[i * n + j] = sig;
        ob[j * n + i] = sig;
      }
    }
  }
}

// Parameter gradients, in the order of Net's pointers (w1, b1, w2, b2, w3, b3, slope, bias).
template <typename T>
struct Grads {
  T *w1, *b1, *w2, *b2, *w3, *b3, *slope, *bias;
};

template <typename T, int64_t HC>
SG_CLONES void backward(const T* w, const T* y, const T* g, int64_t bsz, int64_t n, T eps,
                        Net<T> p, const T* uv, const T* h1, const T* h2, const T* s, T* gw, T* gy,
                        Grads<T> q) {
  const int64_t h = HC > 0 ? HC : p.h;
  const T tiny = std::numeric_limits<T>::min();
  for (int64_t k = 0; k < 2 * h; ++k) q.w1[k] = T(0);
  for (int64_t k = 0; k < h * h; ++k) q.w2[k] = T(0);
  for (int64_t k = 0; k < h; ++k) q.b1[k] = q.b2[k] = q.w3[k] = T(0);
  T gb3 = T(0), gslope = T(0), gbias = T(0);
  T ga1[kMaxHidden], ga2[kMaxHidden], gh1[kMaxHidden];
  int64_t row = 0;
  for (int64_t b = 0; b < bsz; ++b) {
    const int64_t off = b * n * n;
    for (int64_t i = 0; i < n; ++i) {
      if (gw) gw[off + i * n + i] = T(0);
      if (gy) gy[off + i * n + i] = T(0);
      for (int64_t j = i + 1; j < n; ++j, ++row) {
        const T sig = s[row];
        const T gz = (g[off + i * n + j] + g[off + j * n + i]) * (sig * (T(1) - sig));
        const T u = uv[2 * row], v = uv[2 * row + 1];
        const T* a1 = h1 + row * h;
        const T* a2 = h2 + row * h;
        gb3 += gz;
        gslope += gz * u;
        gbias += gz;
#pragma omp simd
        for (int64_t o = 0; o < h; ++o) {
          q.w3[o] += gz * a2[o];
          ga2[o] = (gz * p.w3[o]) * (T(1) - a2[o] * a2[o]);
          q.b2[o] += ga2[o];
          gh1[o] = T(0);
        }
        for (int64_t o = 0; o < h; ++o) {
          const T go = ga2[o];
          T* gw2 = q.w2 + o * h;
          const T* w2 = p.w2 + o * h;
#pragma omp simd
          for (int64_t k = 0; k < h; ++k) {
            gw2[k] += go * a1[k];
            gh1[k] += go * w2[k];
          }
        }
        T gu = p.slope[0] * gz, gv = T(0);
#pragma omp simd reduction(+ : gu, gv)
        for (int64_t o = 0; o < h; ++o) {
          ga1[o] = gh1[o] * (T(1) - a1[o] * a1[o]);
          q.b1[o] += ga1[o];
          q.w1[2 * o] += ga1[o] * u;
          q.w1[2 * o + 1] += ga1[o] * v;
          gu += ga1[o] * p.w1[2 * o];
          gv += ga1[o] * p.w1[2 * o + 1];
        }
        // clamp_min passes the gradient where its input is >= the bound (as torch's).
        const T wij = w[off + i * n + j], yij = y[off + i * n + j];
        const T dw = wij >= T(0) ? T(0.5) * gu / (clamp_min(wij, T(0)) + eps) : T(0);
        const T dy = yij >= tiny ? T(0.5) * gv / clamp_min(yij, tiny) : T(0);
        if (gw) gw[off + i * n + j] = gw[off + j * n + i] = dw;
        if (gy) gy[off + i * n + j] = gy[off + j * n + i] = dy;
      }
    }
  }
  q.b3[0] = gb3;
  q.slope[0] = gslope;
  q.bias[0] = gbias;
}

}  // namespace
}  // namespace sg

#define SG_PAIR_CALIB(SUF, T)                                                                    \
  SG_EXPORT int64_t sg_pair_calib_##SUF(const T* w, const T* y, int64_t bsz, int64_t n,         \
                                        int64_t h, T eps, const T* w1, const T* b1, const T* w2, \
                                        const T* b2, const T* w3, const T* b3, const T* slope,   \
                                        const T* bias, T* out, T* uv, T* h1, T* h2, T* s) {      \
    if (h < 1 || h > sg::kMaxHidden) return 1;                                                   \
    sg::Net<T> p{w1, b1, w2, b2, w3, b3, slope, bias, h};                                        \
    if (h == 16)                                                                                 \
      sg::forward<T, 16>(w, y, bsz, n, eps, p, out, uv, h1, h2, s);                              \
    else                                                                                         \
      sg::forward<T, 0>(w, y, bsz, n, eps, p, out, uv, h1, h2, s);                                    \
    return 0;                                                                                    \
  }                                                                                              \
  SG_EXPORT int64_t sg_pair_calib_back_##SUF(                                                    \
      const T* w, const T* y, const T* g, int64_t bsz, int64_t n, int64_t h, T eps, const T* w1, \
      const T* b1, const T* w2, const T* b2, const T* w3, const T* b3, const T* slope,           \
      const T* bias, const T* uv, const T* h1, const T* h2, const T* s, T* gw, T* gy, T* gw1,    \
      T* gb1, T* gw2, T* gb2, T* gw3, T* gb3, T* gslope, T* gbias) {                             \
    if (h < 1 || h > sg::kMaxHidden) return 1;                                                   \
    sg::Net<T> p{w1, b1, w2, b2, w3, b3, slope, bias, h};                                        \
    sg::Grads<T> q{gw1, gb1, gw2, gb2, gw3, gb3, gslope, gbias};                                 \
    if (h == 16)                                                                                 \
      sg::backward<T, 16>(w, y, g, bsz, n, eps, p, uv, h1, h2, s, gw, gy, q);                    \
    else                                                                                         \
      sg::backward<T, 0>(w, y, g, bsz, n, eps, p, uv, h1, h2, s, gw, gy, q);                          \
    return 0;                                                                                    \
  }

SG_PAIR_CALIB(f32, float)
SG_PAIR_CALIB(f64, double)
