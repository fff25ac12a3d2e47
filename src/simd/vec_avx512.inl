// Vec<16> (a ray packet) in one AVX-512 register, compares straight into mask registers.
template <>
struct Vec<16> {
  __m512 v;
  static HITSCAN_INLINE Vec load(const float* p) { return {_mm512_load_ps(p)}; }
  static HITSCAN_INLINE Vec set1(float x) { return {_mm512_set1_ps(x)}; }
  HITSCAN_INLINE void store(float* p) const { _mm512_store_ps(p, v); }
};
HITSCAN_INLINE Vec<16> operator+(Vec<16> a, Vec<16> b) { return {_mm512_add_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<16> operator-(Vec<16> a, Vec<16> b) { return {_mm512_sub_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<16> operator*(Vec<16> a, Vec<16> b) { return {_mm512_mul_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<16> operator/(Vec<16> a, Vec<16> b) { return {_mm512_div_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<16> min_of(Vec<16> a, Vec<16> b) { return {_mm512_min_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<16> max_of(Vec<16> a, Vec<16> b) { return {_mm512_max_ps(a.v, b.v)}; }
HITSCAN_INLINE unsigned mask_le(Vec<16> a, Vec<16> b) { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_LE_OQ); }
HITSCAN_INLINE unsigned mask_lt(Vec<16> a, Vec<16> b) { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_LT_OQ); }
HITSCAN_INLINE unsigned mask_gt(Vec<16> a, Vec<16> b) { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_GT_OQ); }
HITSCAN_INLINE unsigned mask_eq(Vec<16> a, Vec<16> b) { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_EQ_OQ); }
/// Per lane: if_negative where the sign bit of `sign` is set, else otherwise.
HITSCAN_INLINE Vec<16> select_negative(Vec<16> sign, Vec<16> if_negative, Vec<16> otherwise) {
  return {_mm512_mask_blend_ps(_mm512_movepi32_mask(_mm512_castps_si512(sign.v)), otherwise.v,
                               if_negative.v)};
}
