// Vec<16> (a ray packet) as two Vec<8> halves, for instruction sets without 16-float
// registers. Needs Vec<8> first.
template <>
struct Vec<16> {
  Vec<8> lo, hi;
  static HITSCAN_INLINE Vec load(const float* p) { return {Vec<8>::load(p), Vec<8>::load(p + 8)}; }
  static HITSCAN_INLINE Vec set1(float x) { return {Vec<8>::set1(x), Vec<8>::set1(x)}; }
  HITSCAN_INLINE void store(float* p) const { lo.store(p), hi.store(p + 8); }
};
HITSCAN_INLINE Vec<16> operator+(Vec<16> a, Vec<16> b) { return {a.lo + b.lo, a.hi + b.hi}; }
HITSCAN_INLINE Vec<16> operator-(Vec<16> a, Vec<16> b) { return {a.lo - b.lo, a.hi - b.hi}; }
HITSCAN_INLINE Vec<16> operator*(Vec<16> a, Vec<16> b) { return {a.lo * b.lo, a.hi * b.hi}; }
HITSCAN_INLINE Vec<16> operator/(Vec<16> a, Vec<16> b) { return {a.lo / b.lo, a.hi / b.hi}; }
HITSCAN_INLINE Vec<16> min_of(Vec<16> a, Vec<16> b) { return {min_of(a.lo, b.lo), min_of(a.hi, b.hi)}; }
HITSCAN_INLINE Vec<16> max_of(Vec<16> a, Vec<16> b) { return {max_of(a.lo, b.lo), max_of(a.hi, b.hi)}; }
HITSCAN_INLINE unsigned mask_le(Vec<16> a, Vec<16> b) { return mask_le(a.lo, b.lo) | mask_le(a.hi, b.hi) << 8; }
HITSCAN_INLINE unsigned mask_lt(Vec<16> a, Vec<16> b) { return mask_lt(a.lo, b.lo) | mask_lt(a.hi, b.hi) << 8; }
HITSCAN_INLINE unsigned mask_gt(Vec<16> a, Vec<16> b) { return mask_gt(a.lo, b.lo) | mask_gt(a.hi, b.hi) << 8; }
HITSCAN_INLINE unsigned mask_eq(Vec<16> a, Vec<16> b) { return mask_eq(a.lo, b.lo) | mask_eq(a.hi, b.hi) << 8; }
HITSCAN_INLINE Vec<16> select_negative(Vec<16> s, Vec<16> n, Vec<16> o) {
  return {select_negative(s.lo, n.lo, o.lo), select_negative(s.hi, n.hi, o.hi)};
}
