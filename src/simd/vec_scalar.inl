// Vec<W> for the scalar reference kernels: W plain floats, every operation a loop. Included
// by a kernel translation unit inside its ISA namespace (see traversal/wide_kernel.inl for
// the interface every vec_*.inl provides).
template <int W>
struct Vec {
  float v[W];
  static HITSCAN_INLINE Vec load(const float* p) {
    Vec r;
    for (int i = 0; i < W; ++i) r.v[i] = p[i];
    return r;
  }
  static HITSCAN_INLINE Vec set1(float x) {
    Vec r;
    for (int i = 0; i < W; ++i) r.v[i] = x;
    return r;
  }
  HITSCAN_INLINE void store(float* p) const {
    for (int i = 0; i < W; ++i) p[i] = v[i];
  }
};

#define HITSCAN_VEC_BINARY(op)                                 \
  template <int W>                                             \
  HITSCAN_INLINE Vec<W> operator op(Vec<W> a, Vec<W> b) {      \
    for (int i = 0; i < W; ++i) a.v[i] = a.v[i] op b.v[i];     \
    return a;                                                  \
  }
HITSCAN_VEC_BINARY(+)
HITSCAN_VEC_BINARY(-)
HITSCAN_VEC_BINARY(*)
HITSCAN_VEC_BINARY(/)
#undef HITSCAN_VEC_BINARY

#define HITSCAN_VEC_COMPARE(name, op)                           \
  template <int W>                                              \
  HITSCAN_INLINE unsigned name(Vec<W> a, Vec<W> b) {            \
    unsigned m = 0;                                             \
    for (int i = 0; i < W; ++i) m |= unsigned(a.v[i] op b.v[i]) << i; \
    return m;                                                   \
  }
HITSCAN_VEC_COMPARE(mask_le, <=)
HITSCAN_VEC_COMPARE(mask_lt, <)
HITSCAN_VEC_COMPARE(mask_gt, >)
HITSCAN_VEC_COMPARE(mask_eq, ==)
#undef HITSCAN_VEC_COMPARE

/// a < b ? a : b per lane: b where either is NaN (like minps).
template <int W>
HITSCAN_INLINE Vec<W> min_of(Vec<W> a, Vec<W> b) {
  for (int i = 0; i < W; ++i) a.v[i] = a.v[i] < b.v[i] ? a.v[i] : b.v[i];
  return a;
}
/// a > b ? a : b per lane: b where either is NaN (like maxps).
template <int W>
HITSCAN_INLINE Vec<W> max_of(Vec<W> a, Vec<W> b) {
  for (int i = 0; i < W; ++i) a.v[i] = a.v[i] > b.v[i] ? a.v[i] : b.v[i];
  return a;
}
/// Per lane: if_negative where the sign bit of `sign` is set, else otherwise.
template <int W>
HITSCAN_INLINE Vec<W> select_negative(Vec<W> sign, Vec<W> if_negative, Vec<W> otherwise) {
  for (int i = 0; i < W; ++i) otherwise.v[i] = std::signbit(sign.v[i]) ? if_negative.v[i] : otherwise.v[i];
  return otherwise;
}
