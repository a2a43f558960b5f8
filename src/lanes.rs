//! Four pairs at once: `F4`, four f64 lanes with the element-wise operations of f64, for the pair
//! flux (crate::semidiscretization). Every operation is the scalar operation applied to each
//! lane, in the same order, so a lane's result is the scalar code's result to the bit; what
//! changes is that four independent pairs are in flight, which the compiler packs into vector
//! instructions and the processor overlaps (one pair's flux is a long chain of dependent
//! divisions). Branches become selects: both sides are computed and one is kept per lane.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The number of lanes.
pub const LANES: usize = 4;

/// Four f64 lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct F4(pub [f64; LANES]);

/// Four lane conditions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct M4(pub [bool; LANES]);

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

impl F4 {
    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        F4(std::array::from_fn(f))
    }
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        F4::from_fn(|k| f(self.0[k]))
    }
    #[inline(always)]
    pub fn zip(self, o: F4, f: impl Fn(f64, f64) -> f64) -> Self {
        F4::from_fn(|k| f(self.0[k], o.0[k]))
    }
    #[inline(always)]
    fn test(self, o: F4, f: impl Fn(f64, f64) -> bool) -> M4 {
        M4(std::array::from_fn(|k| f(self.0[k], o.0[k])))
    }
    /// f64::max per lane (NaN handling included).
    #[inline(always)]
    pub fn max(self, o: F4) -> Self {
        self.zip(o, f64::max)
    }
    #[inline(always)]
    pub fn min(self, o: F4) -> Self {
        self.zip(o, f64::min)
    }
    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    pub fn gt(self, o: F4) -> M4 {
        self.test(o, |a, b| a > b)
    }
    #[inline(always)]
    pub fn ge(self, o: F4) -> M4 {
        self.test(o, |a, b| a >= b)
    }
    #[inline(always)]
    pub fn lt(self, o: F4) -> M4 {
        self.test(o, |a, b| a < b)
    }
    #[inline(always)]
    pub fn le(self, o: F4) -> M4 {
        self.test(o, |a, b| a <= b)
    }
}

impl M4 {
    /// Per lane: `a` where the condition holds, else `b`.
    #[inline(always)]
    pub fn select(self, a: F4, b: F4) -> F4 {
        F4::from_fn(|k| if self.0[k] { a.0[k] } else { b.0[k] })
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                F4::from_fn(|k| self.0[k] $op o.0[k])
            }
        }
        impl $tr<f64> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: f64) -> F4 {
                F4::from_fn(|k| self.0[k] $op o)
            }
        }
        impl $tr<F4> for f64 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                F4::from_fn(|k| self $op o.0[k])
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        self.map(|a| -a)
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
