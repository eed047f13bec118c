// Philox4x32-10 of 32 counters at once: the refills of a stream (32 consecutive blocks) and the
// first blocks of 32 episodes' streams (rng.h). The words are Random123's, bit for bit
// (rng_test: against r123::Philox4x32 directly); only how they are computed is ours.
//
// Why by hand: GCC vectorises a loop of r123::Philox4x32 calls over 16 counters at ~3.5 ns a
// block here (widened 64-bit multiplies, shuffles from its array-of-structs). The AVX-512 kernel
// below keeps each counter word of 16 lanes in one register, multiplies the even and odd lanes
// with vpmuludq, and runs two such sets side by side, since one set is bound by the latency of
// its ten rounds: 1.9 ns a block for one set of 16, 1.3 for two (a 2-core AMD EPYC, idle).
#pragma once

#include <Random123/philox.h>

#include <cstdint>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace pgvar {

inline constexpr int kPhiloxLanes = 32;

// out[2j] and out[2j + 1] get block j's words (v0 << 32 | v1, v2 << 32 | v3): the block of the
// counter `base` with word `varying` (0 or 1) increased by j, under `key`, for j < kPhiloxLanes.
inline void PhiloxLanes(r123::Philox4x32::ctr_type base, int varying,
                        r123::Philox4x32::key_type key, uint64_t* out) {
#if defined(__AVX512F__)
  constexpr int kSets = kPhiloxLanes / 16;
  const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const auto word = [](uint32_t v) { return _mm512_set1_epi32(static_cast<int>(v)); };
  __m512i v[4][kSets];  // v[w][s]: counter word w of lanes 16 s .. 16 s + 15
  for (int s = 0; s < kSets; ++s) {
    for (int w = 0; w < 4; ++w) v[w][s] = word(base.v[w]);
    v[varying][s] = _mm512_add_epi32(word(base.v[varying] + 16 * s), iota);
  }
  const __m512i m0 = _mm512_set1_epi64(0xD2511F53u), m1 = _mm512_set1_epi64(0xCD9E8D57u);
  constexpr __mmask16 kOdd = 0xAAAA;
  uint32_t k0 = key.v[0], k1 = key.v[1];
  for (int round = 0; round < 10; ++round) {
    const __m512i key0 = word(k0), key1 = word(k1);
    for (int s = 0; s < kSets; ++s) {
      // 32 x 32 -> 64-bit products of the even lanes, then of the odd ones shifted down; the
      // blends put each lane's low and high halves back in its own 32-bit lane.
      const __m512i even0 = _mm512_mul_epu32(v[0][s], m0);
      const __m512i odd0 = _mm512_mul_epu32(_mm512_srli_epi64(v[0][s], 32), m0);
      const __m512i even1 = _mm512_mul_epu32(v[2][s], m1);
      const __m512i odd1 = _mm512_mul_epu32(_mm512_srli_epi64(v[2][s], 32), m1);
      const __m512i lo0 = _mm512_mask_blend_epi32(kOdd, even0, _mm512_slli_epi64(odd0, 32));
      const __m512i hi0 = _mm512_mask_blend_epi32(kOdd, _mm512_srli_epi64(even0, 32), odd0);
      const __m512i lo1 = _mm512_mask_blend_epi32(kOdd, even1, _mm512_slli_epi64(odd1, 32));
      const __m512i hi1 = _mm512_mask_blend_epi32(kOdd, _mm512_srli_epi64(even1, 32), odd1);
      // Random123's round: {hi1 ^ v1 ^ k0, lo1, hi0 ^ v3 ^ k1, lo0} (0x96: a three-way xor).
      v[0][s] = _mm512_ternarylogic_epi32(hi1, v[1][s], key0, 0x96);
      v[1][s] = lo1;
      v[2][s] = _mm512_ternarylogic_epi32(hi0, v[3][s], key1, 0x96);
      v[3][s] = lo0;
    }
    k0 += 0x9E3779B9u;  // Random123's key bump
    k1 += 0xBB67AE85u;
  }
  for (int s = 0; s < kSets; ++s) {
    // 64-bit words (v0 << 32 | v1 and v2 << 32 | v3) of lanes (4i + k) in x_k's 128-bit lane i,
    // then a 4 x 4 transpose of 128-bit lanes into lane order.
    const __m512i w01lo = _mm512_unpacklo_epi32(v[1][s], v[0][s]);
    const __m512i w01hi = _mm512_unpackhi_epi32(v[1][s], v[0][s]);
    const __m512i w23lo = _mm512_unpacklo_epi32(v[3][s], v[2][s]);
    const __m512i w23hi = _mm512_unpackhi_epi32(v[3][s], v[2][s]);
    const __m512i x0 = _mm512_unpacklo_epi64(w01lo, w23lo),
                  x1 = _mm512_unpackhi_epi64(w01lo, w23lo);
    const __m512i x2 = _mm512_unpacklo_epi64(w01hi, w23hi),
                  x3 = _mm512_unpackhi_epi64(w01hi, w23hi);
    const __m512i t0 = _mm512_shuffle_i64x2(x0, x1, 0x44), t1 = _mm512_shuffle_i64x2(x2, x3, 0x44);
    const __m512i t2 = _mm512_shuffle_i64x2(x0, x1, 0xEE), t3 = _mm512_shuffle_i64x2(x2, x3, 0xEE);
    uint64_t* o = out + 32 * s;
    _mm512_storeu_si512(o, _mm512_shuffle_i64x2(t0, t1, 0x88));
    _mm512_storeu_si512(o + 8, _mm512_shuffle_i64x2(t0, t1, 0xDD));
    _mm512_storeu_si512(o + 16, _mm512_shuffle_i64x2(t2, t3, 0x88));
    _mm512_storeu_si512(o + 24, _mm512_shuffle_i64x2(t2, t3, 0xDD));
  }
#else
  for (int j = 0; j < kPhiloxLanes; ++j) {  // independent counters: left to the vectoriser
    r123::Philox4x32::ctr_type c = base;
    c.v[varying] += static_cast<uint32_t>(j);
    const r123::Philox4x32::ctr_type r = r123::Philox4x32()(c, key);
    out[2 * j] = (uint64_t{r.v[0]} << 32) | r.v[1];
    out[2 * j + 1] = (uint64_t{r.v[2]} << 32) | r.v[3];
  }
#endif
}

}  // namespace pgvar
