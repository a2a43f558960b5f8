//! Four pairs at once: `F4`, four f64 lanes with the element-wise operations of f64, for the pair
//! flux (crate::semidiscretization). Every operation is the scalar operation applied to each
//! lane, in the same order, so a lane's result is the scalar code's result to the bit; what
//! changes is that four independent pairs are in flight, as vector instructions (module `simd`)
//! that the processor overlaps (one pair's flux is a long chain of dependent divisions).
//! Branches become selects: both sides are computed and one is kept per lane.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The number of lanes.
pub const LANES: usize = 4;

/// Four f64 lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct F4(pub [f64; LANES]);

/// Four lane conditions: each lane all ones (true) or all zeros (false), as the vector
/// comparisons give them.
#[derive(Clone, Copy, Debug)]
pub struct M4(F4);

/// Four 2-vectors, one per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V4 {
    pub x: F4,
    pub y: F4,
}

/// What [`crate::eos`]'s powers and roots need of a number: the same code runs on one f64 and on
/// four lanes, so both give the same bits.
pub trait Real: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> {
    fn splat(a: f64) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn splat(a: f64) -> Self {
        a
    }
}

impl Real for F4 {
    #[inline(always)]
    fn splat(a: f64) -> Self {
        F4([a; LANES])
    }
}

/// The element-wise operations, written as SSE2 instructions on the two halves of a lane group
/// on x86_64 (SSE2 is part of its baseline, so these run on every x86_64 processor; inside
/// [`crate::semidiscretization`]'s AVX2 copy they are VEX-encoded). Left to the compiler, the
/// operations on `[f64; 4]` came out largely scalar — one `divsd`, `maxsd` or `blendvpd` per
/// lane — in the pair flux. Each instruction is the IEEE operation of its scalar counterpart,
/// so a lane's result is the scalar one to the bit.
#[cfg(all(target_arch = "x86_64", not(target_feature = "avx")))]
mod simd {
    use super::F4;
    use std::arch::x86_64::*;

    #[inline(always)]
    pub fn halves(a: F4) -> [__m128d; 2] {
        // SAFETY: [f64; 4] and [__m128d; 2] are 32 plain bytes, every bit pattern valid in both
        unsafe { std::mem::transmute::<[f64; 4], [__m128d; 2]>(a.0) }
    }
    #[inline(always)]
    pub fn join(h: [__m128d; 2]) -> F4 {
        // SAFETY: as in `halves`
        F4(unsafe { std::mem::transmute::<[__m128d; 2], [f64; 4]>(h) })
    }
    macro_rules! binary {
        ($($name:ident => $intr:ident),* $(,)?) => {$(
            #[inline(always)]
            pub fn $name(a: F4, b: F4) -> F4 {
                let (a, b) = (halves(a), halves(b));
                // SAFETY: SSE2 is always enabled on x86_64
                unsafe { join([$intr(a[0], b[0]), $intr(a[1], b[1])]) }
            }
        )*};
    }
    binary!(add => _mm_add_pd, sub => _mm_sub_pd, mul => _mm_mul_pd, div => _mm_div_pd,
        and => _mm_and_pd, or => _mm_or_pd, xor => _mm_xor_pd, andnot => _mm_andnot_pd,
        gt => _mm_cmpgt_pd, ge => _mm_cmpge_pd, lt => _mm_cmplt_pd, le => _mm_cmple_pd,
        unord => _mm_cmpunord_pd);
    #[inline(always)]
    pub fn sqrt(a: F4) -> F4 {
        let a = halves(a);
        // SAFETY: SSE2 is always enabled on x86_64
        unsafe { join([_mm_sqrt_pd(a[0]), _mm_sqrt_pd(a[1])]) }
    }
    #[inline(always)]
    pub fn any(m: F4) -> bool {
        let h = halves(m);
        // SAFETY: SSE2 is always enabled on x86_64
        unsafe { (_mm_movemask_pd(h[0]) | _mm_movemask_pd(h[1])) != 0 }
    }
}

/// The same operations as one 256-bit AVX instruction each, where the whole build targets a
/// processor with AVX (`-C target-cpu=native` on one that has it): the IEEE operations again,
/// so the same bits, at twice the width.
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
mod simd {
    use super::F4;
    use std::arch::x86_64::*;

    #[inline(always)]
    fn v(a: F4) -> __m256d {
        // SAFETY: [f64; 4] and __m256d are 32 plain bytes, every bit pattern valid in both
        unsafe { std::mem::transmute::<[f64; 4], __m256d>(a.0) }
    }
    #[inline(always)]
    fn f(a: __m256d) -> F4 {
        // SAFETY: as in `v`
        F4(unsafe { std::mem::transmute::<__m256d, [f64; 4]>(a) })
    }
    macro_rules! binary {
        ($($name:ident => $e:expr),* $(,)?) => {$(
            #[inline(always)]
            pub fn $name(a: F4, b: F4) -> F4 {
                // SAFETY: the build targets AVX
                unsafe { f($e(v(a), v(b))) }
            }
        )*};
    }
    binary!(add => _mm256_add_pd, sub => _mm256_sub_pd, mul => _mm256_mul_pd, div => _mm256_div_pd,
        and => _mm256_and_pd, or => _mm256_or_pd, xor => _mm256_xor_pd, andnot => _mm256_andnot_pd,
        gt => _mm256_cmp_pd::<_CMP_GT_OS>, ge => _mm256_cmp_pd::<_CMP_GE_OS>,
        lt => _mm256_cmp_pd::<_CMP_LT_OS>, le => _mm256_cmp_pd::<_CMP_LE_OS>,
        unord => _mm256_cmp_pd::<_CMP_UNORD_Q>);
    #[inline(always)]
    pub fn sqrt(a: F4) -> F4 {
        // SAFETY: the build targets AVX
        unsafe { f(_mm256_sqrt_pd(v(a))) }
    }
    #[inline(always)]
    pub fn any(m: F4) -> bool {
        // SAFETY: the build targets AVX
        unsafe { _mm256_movemask_pd(v(m)) != 0 }
    }
}

/// The same operations lane by lane, elsewhere.
#[cfg(not(target_arch = "x86_64"))]
mod simd {
    use super::F4;
    const ONES: f64 = f64::from_bits(u64::MAX);
    macro_rules! binary {
        ($($name:ident => |$a:ident, $b:ident| $e:expr),* $(,)?) => {$(
            #[inline(always)]
            pub fn $name(x: F4, y: F4) -> F4 {
                F4::from_fn(|k| {
                    let ($a, $b) = (x.0[k], y.0[k]);
                    $e
                })
            }
        )*};
    }
    fn mask(c: bool) -> f64 {
        if c {
            ONES
        } else {
            0.0
        }
    }
    fn bits(a: f64, b: f64, f: impl Fn(u64, u64) -> u64) -> f64 {
        f64::from_bits(f(a.to_bits(), b.to_bits()))
    }
    binary!(add => |a, b| a + b, sub => |a, b| a - b, mul => |a, b| a * b, div => |a, b| a / b,
        and => |a, b| bits(a, b, |a, b| a & b), or => |a, b| bits(a, b, |a, b| a | b),
        xor => |a, b| bits(a, b, |a, b| a ^ b), andnot => |a, b| bits(a, b, |a, b| !a & b),
        gt => |a, b| mask(a > b), ge => |a, b| mask(a >= b), lt => |a, b| mask(a < b),
        le => |a, b| mask(a <= b), unord => |a, b| mask(a.is_nan() || b.is_nan()));
    pub fn any(m: F4) -> bool {
        m.0.iter().any(|a| a.to_bits() != 0)
    }
    pub fn sqrt(a: F4) -> F4 {
        a.map(f64::sqrt)
    }
}

impl F4 {
    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        F4(std::array::from_fn(f))
    }
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        F4::from_fn(|k| f(self.0[k]))
    }
    /// f64::max per lane: `o` where o > self or self is NaN, else self — the compiled form of
    /// `f64::max` on x86_64 (maxsd, then the NaN blend), so signed zeros come out the same too.
    #[inline(always)]
    pub fn max(self, o: F4) -> Self {
        M4(simd::or(simd::gt(o, self), simd::unord(self, self))).select(o, self)
    }
    /// f64::min per lane: `o` where o < self or self is NaN, else self (see [`F4::max`]).
    #[inline(always)]
    pub fn min(self, o: F4) -> Self {
        M4(simd::or(simd::lt(o, self), simd::unord(self, self))).select(o, self)
    }
    /// f64::sqrt per lane (correctly rounded in both).
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        simd::sqrt(self)
    }
    #[inline(always)]
    pub fn abs(self) -> Self {
        simd::andnot(F4::splat(-0.0), self)
    }
    /// Lanes that are NaN.
    #[inline(always)]
    pub fn is_nan(self) -> M4 {
        M4(simd::unord(self, self))
    }
    #[inline(always)]
    pub fn gt(self, o: F4) -> M4 {
        M4(simd::gt(self, o))
    }
    #[inline(always)]
    pub fn ge(self, o: F4) -> M4 {
        M4(simd::ge(self, o))
    }
    #[inline(always)]
    pub fn lt(self, o: F4) -> M4 {
        M4(simd::lt(self, o))
    }
    #[inline(always)]
    pub fn le(self, o: F4) -> M4 {
        M4(simd::le(self, o))
    }
}

impl M4 {
    /// Per lane: `a` where the condition holds, else `b`.
    #[inline(always)]
    pub fn select(self, a: F4, b: F4) -> F4 {
        simd::or(simd::and(self.0, a), simd::andnot(self.0, b))
    }
    /// Per lane: either condition.
    #[inline(always)]
    pub fn or(self, o: M4) -> M4 {
        M4(simd::or(self.0, o.0))
    }
    /// Whether the condition holds in some lane.
    #[inline(always)]
    pub fn any(self) -> bool {
        simd::any(self.0)
    }
    /// Lane k of the condition.
    #[inline(always)]
    pub fn lane(self, k: usize) -> bool {
        self.0 .0[k].to_bits() != 0
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                simd::$f(self, o)
            }
        }
        impl $tr<f64> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: f64) -> F4 {
                simd::$f(self, F4::splat(o))
            }
        }
        impl $tr<F4> for f64 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                simd::$f(F4::splat(self), o)
            }
        }
    };
}
lane_op!(Add, add);
lane_op!(Sub, sub);
lane_op!(Mul, mul);
lane_op!(Div, div);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        simd::xor(F4::splat(-0.0), self)
    }
}

impl V4 {
    #[inline(always)]
    pub fn new(x: F4, y: F4) -> Self {
        V4 { x, y }
    }
    /// The lanes of four 2-vectors.
    #[inline(always)]
    pub fn gather(f: impl Fn(usize) -> crate::Vec2) -> Self {
        let v: [crate::Vec2; LANES] = std::array::from_fn(f);
        V4 { x: F4::from_fn(|k| v[k][0]), y: F4::from_fn(|k| v[k][1]) }
    }
    /// Lane k as a 2-vector.
    #[inline(always)]
    pub fn lane(&self, k: usize) -> crate::Vec2 {
        crate::Vec2::new(self.x.0[k], self.y.0[k])
    }
    /// x·o in nalgebra's order: x₀o₀ + x₁o₁.
    #[inline(always)]
    pub fn dot(self, o: V4) -> F4 {
        self.x * o.x + self.y * o.y
    }
}

impl Add for V4 {
    type Output = V4;
    #[inline(always)]
    fn add(self, o: V4) -> V4 {
        V4 { x: self.x + o.x, y: self.y + o.y }
    }
}
impl Sub for V4 {
    type Output = V4;
    #[inline(always)]
    fn sub(self, o: V4) -> V4 {
        V4 { x: self.x - o.x, y: self.y - o.y }
    }
}
impl Mul<F4> for V4 {
    type Output = V4;
    #[inline(always)]
    fn mul(self, o: F4) -> V4 {
        V4 { x: self.x * o, y: self.y * o }
    }
}
impl Mul<f64> for V4 {
    type Output = V4;
    #[inline(always)]
    fn mul(self, o: f64) -> V4 {
        V4 { x: self.x * o, y: self.y * o }
    }
}
impl Div<F4> for V4 {
    type Output = V4;
    #[inline(always)]
    fn div(self, o: F4) -> V4 {
        V4 { x: self.x / o, y: self.y / o }
    }
}
impl Neg for V4 {
    type Output = V4;
    #[inline(always)]
    fn neg(self) -> V4 {
        V4 { x: -self.x, y: -self.y }
    }
}

/// Four 2×2 matrices, one per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct M2x4 {
    /// Entries (0, 0), (0, 1), (1, 0), (1, 1).
    pub a: [F4; 4],
}

impl M2x4 {
    #[inline(always)]
    pub fn gather(f: impl Fn(usize) -> crate::Mat2) -> Self {
        let m: [crate::Mat2; LANES] = std::array::from_fn(f);
        M2x4 {
            a: [
                F4::from_fn(|k| m[k][(0, 0)]),
                F4::from_fn(|k| m[k][(0, 1)]),
                F4::from_fn(|k| m[k][(1, 0)]),
                F4::from_fn(|k| m[k][(1, 1)]),
            ],
        }
    }
    /// M v, row r being M_r0 v₀ + M_r1 v₁ (the sum of two rounded products, as nalgebra's).
    #[inline(always)]
    pub fn mul_vec(&self, v: V4) -> V4 {
        V4 { x: self.a[0] * v.x + self.a[1] * v.y, y: self.a[2] * v.x + self.a[3] * v.y }
    }
}

/// Whether lane k of `a` is `b` to the bit (NaN included), for the tests that hold each four-lane
/// form to its scalar form.
#[cfg(test)]
pub fn same_bits(a: F4, k: usize, b: f64) -> bool {
    a.0[k].to_bits() == b.to_bits()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hint::black_box;

    /// Each lane operation is its f64 operation to the bit, over signed zeros, infinities, NaN
    /// and ordinary values, with the operands in every order (the scalar side through
    /// `black_box`, so that it is the compiled operation, not a constant folded by the compiler).
    #[test]
    fn every_lane_operation_is_the_scalar_one() {
        let vals = [-2.5, -1e-300, -0.0, 0.0, 1e-300, 0.75, 3.0, f64::INFINITY, f64::NEG_INFINITY, f64::NAN];
        let f = |a: f64| black_box(a);
        for &a in &vals {
            for w in vals.chunks(4).chain([&vals[7..10], &vals[2..4]]) {
                let b = F4::from_fn(|k| w[k % w.len()]);
                let a4 = F4::splat(a);
                for (x, y, swap) in [(a4, b, false), (b, a4, true)] {
                    for k in 0..LANES {
                        let (p, q) = if swap { (b.0[k], a) } else { (a, b.0[k]) };
                        let same = |r: F4, s: f64, what: &str| {
                            assert!(same_bits(r, k, s), "{what}({p}, {q}): {} against {s}", r.0[k]);
                        };
                        same(x + y, f(p) + f(q), "add");
                        same(x - y, f(p) - f(q), "sub");
                        same(x * y, f(p) * f(q), "mul");
                        same(x / y, f(p) / f(q), "div");
                        same(x.max(y), f(p).max(f(q)), "max");
                        same(x.min(y), f(p).min(f(q)), "min");
                        same(x.abs(), f(p).abs(), "abs");
                        same(x.sqrt(), f(p).sqrt(), "sqrt");
                        same(-x, -f(p), "neg");
                        assert_eq!(x.gt(y).lane(k), f(p) > f(q));
                        assert_eq!(x.ge(y).lane(k), f(p) >= f(q));
                        assert_eq!(x.lt(y).lane(k), f(p) < f(q));
                        assert_eq!(x.le(y).lane(k), f(p) <= f(q));
                        assert_eq!(x.is_nan().lane(k), p.is_nan());
                        same(x.gt(y).select(x, y), if f(p) > f(q) { p } else { q }, "select");
                    }
                    assert_eq!(x.is_nan().any(), (0..LANES).any(|k| x.0[k].is_nan()));
                }
            }
        }
    }
}
