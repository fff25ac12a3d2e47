// Vec<8> on AVX registers. Needs vec_sse4.inl first (Vec<4>, and HITSCAN_VEC_AVX512_MASKS to
// use AVX-512VL mask compares); included within a target region enabling AVX2 at least.
template <>
struct Vec<8> {
  __m256 v;
  static HITSCAN_INLINE Vec load(const float* p) { return {_mm256_load_ps(p)}; }
  static HITSCAN_INLINE Vec set1(float x) { return {_mm256_set1_ps(x)}; }
  HITSCAN_INLINE void store(float* p) const { _mm256_store_ps(p, v); }
};
HITSCAN_INLINE Vec<8> operator+(Vec<8> a, Vec<8> b) { return {_mm256_add_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<8> operator-(Vec<8> a, Vec<8> b) { return {_mm256_sub_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<8> operator*(Vec<8> a, Vec<8> b) { return {_mm256_mul_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<8> operator/(Vec<8> a, Vec<8> b) { return {_mm256_div_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<8> min_of(Vec<8> a, Vec<8> b) { return {_mm256_min_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<8> max_of(Vec<8> a, Vec<8> b) { return {_mm256_max_ps(a.v, b.v)}; }
#if defined(HITSCAN_VEC_AVX512_MASKS)
HITSCAN_INLINE unsigned mask_le(Vec<8> a, Vec<8> b) { return _mm256_cmp_ps_mask(a.v, b.v, _CMP_LE_OQ); }
HITSCAN_INLINE unsigned mask_lt(Vec<8> a, Vec<8> b) { return _mm256_cmp_ps_mask(a.v, b.v, _CMP_LT_OQ); }
HITSCAN_INLINE unsigned mask_gt(Vec<8> a, Vec<8> b) { return _mm256_cmp_ps_mask(a.v, b.v, _CMP_GT_OQ); }
HITSCAN_INLINE unsigned mask_eq(Vec<8> a, Vec<8> b) { return _mm256_cmp_ps_mask(a.v, b.v, _CMP_EQ_OQ); }
#else
HITSCAN_INLINE unsigned mask_le(Vec<8> a, Vec<8> b) { return unsigned(_mm256_movemask_ps(_mm256_cmp_ps(a.v, b.v, _CMP_LE_OQ))); }
HITSCAN_INLINE unsigned mask_lt(Vec<8> a, Vec<8> b) { return unsigned(_mm256_movemask_ps(_mm256_cmp_ps(a.v, b.v, _CMP_LT_OQ))); }
HITSCAN_INLINE unsigned mask_gt(Vec<8> a, Vec<8> b) { return unsigned(_mm256_movemask_ps(_mm256_cmp_ps(a.v, b.v, _CMP_GT_OQ))); }
HITSCAN_INLINE unsigned mask_eq(Vec<8> a, Vec<8> b) { return unsigned(_mm256_movemask_ps(_mm256_cmp_ps(a.v, b.v, _CMP_EQ_OQ))); }
#endif
/// Per lane: if_negative where the sign bit of `sign` is set, else otherwise.
HITSCAN_INLINE Vec<8> select_negative(Vec<8> sign, Vec<8> if_negative, Vec<8> otherwise) {
  return {_mm256_blendv_ps(otherwise.v, if_negative.v, sign.v)};
}
