// Vec<8> as two Vec<4> halves, for 8-wide nodes on SSE-only CPUs. Needs vec_sse4.inl first.
template <>
struct Vec<8> {
  Vec<4> lo, hi;
  static HITSCAN_INLINE Vec load(const float* p) { return {Vec<4>::load(p), Vec<4>::load(p + 4)}; }
  static HITSCAN_INLINE Vec set1(float x) { return {Vec<4>::set1(x), Vec<4>::set1(x)}; }
  HITSCAN_INLINE void store(float* p) const { lo.store(p), hi.store(p + 4); }
};
HITSCAN_INLINE Vec<8> operator+(Vec<8> a, Vec<8> b) { return {a.lo + b.lo, a.hi + b.hi}; }
HITSCAN_INLINE Vec<8> operator-(Vec<8> a, Vec<8> b) { return {a.lo - b.lo, a.hi - b.hi}; }
HITSCAN_INLINE Vec<8> operator*(Vec<8> a, Vec<8> b) { return {a.lo * b.lo, a.hi * b.hi}; }
HITSCAN_INLINE Vec<8> operator/(Vec<8> a, Vec<8> b) { return {a.lo / b.lo, a.hi / b.hi}; }
HITSCAN_INLINE Vec<8> min_of(Vec<8> a, Vec<8> b) { return {min_of(a.lo, b.lo), min_of(a.hi, b.hi)}; }
HITSCAN_INLINE Vec<8> max_of(Vec<8> a, Vec<8> b) { return {max_of(a.lo, b.lo), max_of(a.hi, b.hi)}; }
HITSCAN_INLINE unsigned mask_le(Vec<8> a, Vec<8> b) { return mask_le(a.lo, b.lo) | mask_le(a.hi, b.hi) << 4; }
HITSCAN_INLINE unsigned mask_lt(Vec<8> a, Vec<8> b) { return mask_lt(a.lo, b.lo) | mask_lt(a.hi, b.hi) << 4; }
HITSCAN_INLINE unsigned mask_gt(Vec<8> a, Vec<8> b) { return mask_gt(a.lo, b.lo) | mask_gt(a.hi, b.hi) << 4; }
HITSCAN_INLINE unsigned mask_eq(Vec<8> a, Vec<8> b) { return mask_eq(a.lo, b.lo) | mask_eq(a.hi, b.hi) << 4; }
HITSCAN_INLINE Vec<8> select_negative(Vec<8> s, Vec<8> n, Vec<8> o) {
  return {select_negative(s.lo, n.lo, o.lo), select_negative(s.hi, n.hi, o.hi)};
}
