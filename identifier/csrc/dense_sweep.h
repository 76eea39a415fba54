// Forward sweep of the dense layout: raw[i] = sum_{j != i} max(0, om_i + om_j + neg_ij) from the
// upper triangle of neg = -2Y (row-major n x n, symmetric; only i < j is read). Each pair is
// computed once and added to both endpoints, so half the array is read; rows are taken four at a
// time so raw[j] is loaded and stored once per four pairs. An AVX2 variant (explicit 256-bit
// vectors, vmax for the relu) is chosen at run time when the CPU has it.
#pragma once

#include <immintrin.h>

#include <cstdint>
#include <type_traits>

#include "common.h"

#ifndef SG_ALLOW_AVX2
#define SG_ALLOW_AVX2 1  // -DSG_ALLOW_AVX2=0 forces the portable sweep (for testing it)
#endif

namespace sg {


// raw[j] = sum_{i != j} max(0, om_i + om_j + neg_ij)  (neg is symmetric; only i < j is read).
// Rows are taken four at a time so raw[j] is loaded and stored once per four pairs.
template <typename T>
inline __attribute__((always_inline)) void tri_rowsums(const T* __restrict neg,
                                                       const T* __restrict om,
                                                       T* __restrict raw, int64_t n) {
  for (int64_t j = 0; j < n; ++j) raw[j] = T(0);
  int64_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const T* __restrict r0 = neg + i * n;
    const T* __restrict r1 = r0 + n;
    const T* __restrict r2 = r1 + n;
    const T* __restrict r3 = r2 + n;
    const T o0 = om[i], o1 = om[i + 1], o2 = om[i + 2], o3 = om[i + 3];
    // pairs inside the block of four rows
    const T w01 = relu((o0 + o1) + r0[i + 1]), w02 = relu((o0 + o2) + r0[i + 2]);
    const T w03 = relu((o0 + o3) + r0[i + 3]), w12 = relu((o1 + o2) + r1[i + 2]);
    const T w13 = relu((o1 + o3) + r1[i + 3]), w23 = relu((o2 + o3) + r2[i + 3]);
    T s0 = T(0), s1 = T(0), s2 = T(0), s3 = T(0);
#pragma omp simd reduction(+ : s0, s1, s2, s3)
    for (int64_t j = i + 4; j < n; ++j) {
      const T oj = om[j];
      const T w0 = relu((o0 + oj) + r0[j]), w1 = relu((o1 + oj) + r1[j]);
      const T w2 = relu((o2 + oj) + r2[j]), w3 = relu((o3 + oj) + r3[j]);
      s0 += w0;
      s1 += w1;
      s2 += w2;
      s3 += w3;
      raw[j] += (w0 + w1) + (w2 + w3);
    }
    raw[i] += s0 + ((w01 + w02) + w03);
    raw[i + 1] += s1 + ((w01 + w12) + w13);
    raw[i + 2] += s2 + ((w02 + w12) + w23);
    raw[i + 3] += s3 + ((w03 + w13) + w23);
  }
  for (; i < n; ++i) {  // the last n mod 4 rows
    const T* __restrict row = neg + i * n;
    const T oi = om[i];
    for (int64_t j = i + 1; j < n; ++j) {
      const T w = relu((oi + om[j]) + row[j]);
      raw[i] += w;
      raw[j] += w;
    }
  }
}

// AVX2 variant of tri_rowsums (explicit 256-bit vectors; vmax instead of compare + mask).
#define SG_AVX2 __attribute__((target("avx2"), always_inline)) static inline
struct Avx2F32 {
  using T = float;
  using V = __m256;
  static constexpr int64_t L = 8;
  SG_AVX2 V load(const T* p) { return _mm256_loadu_ps(p); }
  SG_AVX2 void store(T* p, V v) { _mm256_storeu_ps(p, v); }
  SG_AVX2 V set1(T x) { return _mm256_set1_ps(x); }
  SG_AVX2 V zero() { return _mm256_setzero_ps(); }
  SG_AVX2 V add(V a, V b) { return _mm256_add_ps(a, b); }
  SG_AVX2 V relu(V a, V z) { return _mm256_max_ps(a, z); }
  SG_AVX2 T hsum(V v) {
    alignas(32) T t[L];
    _mm256_store_ps(t, v);
    return ((t[0] + t[1]) + (t[2] + t[3])) + ((t[4] + t[5]) + (t[6] + t[7]));
  }
};
struct Avx2F64 {
  using T = double;
  using V = __m256d;
  static constexpr int64_t L = 4;
  SG_AVX2 V load(const T* p) { return _mm256_loadu_pd(p); }
  SG_AVX2 void store(T* p, V v) { _mm256_storeu_pd(p, v); }
  SG_AVX2 V set1(T x) { return _mm256_set1_pd(x); }
  SG_AVX2 V zero() { return _mm256_setzero_pd(); }
  SG_AVX2 V add(V a, V b) { return _mm256_add_pd(a, b); }
  SG_AVX2 V relu(V a, V z) { return _mm256_max_pd(a, z); }
  SG_AVX2 T hsum(V v) {
    alignas(32) T t[L];
    _mm256_store_pd(t, v);
    return (t[0] + t[1]) + (t[2] + t[3]);
  }
};
#undef SG_AVX2

template <class O>
__attribute__((target("avx2"))) void tri_rowsums_avx2(const typename O::T* __restrict neg,
                                                      const typename O::T* __restrict om,
                                                      typename O::T* __restrict raw, int64_t n) {
  using T = typename O::T;
  using V = typename O::V;
  for (int64_t j = 0; j < n; ++j) raw[j] = T(0);
  const V z = O::zero();
  int64_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const T* __restrict r0 = neg + i * n;
    const T* __restrict r1 = r0 + n;
    const T* __restrict r2 = r1 + n;
    const T* __restrict r3 = r2 + n;
    const T o0 = om[i], o1 = om[i + 1], o2 = om[i + 2], o3 = om[i + 3];
    const T w01 = relu((o0 + o1) + r0[i + 1]), w02 = relu((o0 + o2) + r0[i + 2]);
    const T w03 = relu((o0 + o3) + r0[i + 3]), w12 = relu((o1 + o2) + r1[i + 2]);
    const T w13 = relu((o1 + o3) + r1[i + 3]), w23 = relu((o2 + o3) + r2[i + 3]);
    const V v0 = O::set1(o0), v1 = O::set1(o1), v2 = O::set1(o2), v3 = O::set1(o3);
    V s0 = z, s1 = z, s2 = z, s3 = z;
    int64_t j = i + 4;
    for (; j + O::L <= n; j += O::L) {
      const V oj = O::load(om + j);
      const V a0 = O::relu(O::add(O::add(v0, oj), O::load(r0 + j)), z);
      const V a1 = O::relu(O::add(O::add(v1, oj), O::load(r1 + j)), z);
      const V a2 = O::relu(O::add(O::add(v2, oj), O::load(r2 + j)), z);
      const V a3 = O::relu(O::add(O::add(v3, oj), O::load(r3 + j)), z);
      s0 = O::add(s0, a0);
      s1 = O::add(s1, a1);
      s2 = O::add(s2, a2);
      s3 = O::add(s3, a3);
      O::store(raw + j, O::add(O::load(raw + j), O::add(O::add(a0, a1), O::add(a2, a3))));
    }
    T t0 = O::hsum(s0), t1 = O::hsum(s1), t2 = O::hsum(s2), t3 = O::hsum(s3);
    for (; j < n; ++j) {
      const T oj = om[j];
      const T w0 = relu((o0 + oj) + r0[j]), w1 = relu((o1 + oj) + r1[j]);
      const T w2 = relu((o2 + oj) + r2[j]), w3 = relu((o3 + oj) + r3[j]);
      t0 += w0;
      t1 += w1;
      t2 += w2;
      t3 += w3;
      raw[j] += (w0 + w1) + (w2 + w3);
    }
    raw[i] += t0 + ((w01 + w02) + w03);
    raw[i + 1] += t1 + ((w01 + w12) + w13);
    raw[i + 2] += t2 + ((w02 + w12) + w23);
    raw[i + 3] += t3 + ((w03 + w13) + w23);
  }
  for (; i < n; ++i) {
    const T* __restrict row = neg + i * n;
    const T oi = om[i];
    for (int64_t j = i + 1; j < n; ++j) {
      const T w = relu((oi + om[j]) + row[j]);
      raw[i] += w;
      raw[j] += w;
    }
  }
}

template <typename T>
void tri_rowsums_base(const T* neg, const T* om, T* raw, int64_t n) {
  tri_rowsums<T>(neg, om, raw, n);
}

template <typename T>
void rowsums(const T* neg, const T* om, T* raw, int64_t n) {
  static const bool avx2 = SG_ALLOW_AVX2 && __builtin_cpu_supports("avx2");
  if (avx2) {
    if constexpr (std::is_same_v<T, float>) {
      tri_rowsums_avx2<Avx2F32>(neg, om, raw, n);
    } else {
      tri_rowsums_avx2<Avx2F64>(neg, om, raw, n);
    }
  } else {
    tri_rowsums_base<T>(neg, om, raw, n);
  }
}

}  // namespace sg
