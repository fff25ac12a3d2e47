// Vec<4> on SSE registers, and Vec<8> as two of them. Included inside a kernel TU's ISA
// namespace, within a "#pragma GCC target" region that enables SSE4.2 at least.
template <int W>
struct Vec;

template <>
struct Vec<4> {
  __m128 v;
  static HITSCAN_INLINE Vec load(const float* p) { return {_mm_load_ps(p)}; }
  static HITSCAN_INLINE Vec set1(float x) { return {_mm_set1_ps(x)}; }
  HITSCAN_INLINE void store(float* p) const { _mm_store_ps(p, v); }
};
HITSCAN_INLINE Vec<4> operator+(Vec<4> a, Vec<4> b) { return {_mm_add_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<4> operator-(Vec<4> a, Vec<4> b) { return {_mm_sub_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<4> operator*(Vec<4> a, Vec<4> b) { return {_mm_mul_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<4> operator/(Vec<4> a, Vec<4> b) { return {_mm_div_ps(a.v, b.v)}; }
// minps/maxps return the second operand when either is NaN: a < b ? a : b, a > b ? a : b.
HITSCAN_INLINE Vec<4> min_of(Vec<4> a, Vec<4> b) { return {_mm_min_ps(a.v, b.v)}; }
HITSCAN_INLINE Vec<4> max_of(Vec<4> a, Vec<4> b) { return {_mm_max_ps(a.v, b.v)}; }
#if defined(HITSCAN_VEC_AVX512_MASKS)
HITSCAN_INLINE unsigned mask_le(Vec<4> a, Vec<4> b) { return _mm_cmp_ps_mask(a.v, b.v, _CMP_LE_OQ); }
HITSCAN_INLINE unsigned mask_lt(Vec<4> a, Vec<4> b) { return _mm_cmp_ps_mask(a.v, b.v, _CMP_LT_OQ); }
HITSCAN_INLINE unsigned mask_gt(Vec<4> a, Vec<4> b) { return _mm_cmp_ps_mask(a.v, b.v, _CMP_GT_OQ); }
HITSCAN_INLINE unsigned mask_eq(Vec<4> a, Vec<4> b) { return _mm_cmp_ps_mask(a.v, b.v, _CMP_EQ_OQ); }
#else
HITSCAN_INLINE unsigned mask_le(Vec<4> a, Vec<4> b) { return unsigned(_mm_movemask_ps(_mm_cmple_ps(a.v, b.v))); }
HITSCAN_INLINE unsigned mask_lt(Vec<4> a, Vec<4> b) { return unsigned(_mm_movemask_ps(_mm_cmplt_ps(a.v, b.v))); }
HITSCAN_INLINE unsigned mask_gt(Vec<4> a, Vec<4> b) { return unsigned(_mm_movemask_ps(_mm_cmpgt_ps(a.v, b.v))); }
HITSCAN_INLINE unsigned mask_eq(Vec<4> a, Vec<4> b) { return unsigned(_mm_movemask_ps(_mm_cmpeq_ps(a.v, b.v))); }
#endif
/// Per lane: if_negative where the sign bit of `sign` is set, else otherwise.
HITSCAN_INLINE Vec<4> select_negative(Vec<4> sign, Vec<4> if_negative, Vec<4> otherwise) {
  return {_mm_blendv_ps(otherwise.v, if_negative.v, sign.v)};
}
