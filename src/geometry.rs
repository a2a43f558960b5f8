//! The computational box and its periodic minimum image (method.md §10.1).

use crate::lanes::{Real, F4, V4};
use crate::Vec2;

/// An axis-aligned box [lo, hi]; each axis is periodic or not.
#[derive(Clone, Copy, Debug)]
pub struct Domain {
    pub lo: Vec2,
    pub hi: Vec2,
    pub periodic: [bool; 2],
}

impl Domain {
    #[inline]
    pub fn length(&self) -> Vec2 {
        self.hi - self.lo
    }

    /// Minimum-image vector of a difference d = x_a − x_b, for |d| < 1.5 L on periodic axes
    /// (positions lie in the box, or within one step's travel of it during Runge–Kutta stages).
    #[inline]
    pub fn min_image(&self, mut d: Vec2) -> Vec2 {
        for a in 0..2 {
            if self.periodic[a] {
                let len = self.hi[a] - self.lo[a];
                if d[a] > 0.5 * len {
                    d[a] -= len;
                } else if d[a] < -0.5 * len {
                    d[a] += len;
                }
            }
        }
        d
    }

    /// [`Domain::min_image`] of four differences, each lane the scalar result to the bit.
    #[inline(always)]
    pub fn min_image4(&self, d: V4) -> V4 {
        let axis = |a: usize, d: F4| {
            if !self.periodic[a] {
                return d;
            }
            let len = self.hi[a] - self.lo[a];
            let (up, down) = (d.gt(F4::splat(0.5 * len)), d.lt(F4::splat(-0.5 * len)));
            up.select(d - len, down.select(d + len, d))
        };
        V4::new(axis(0, d.x), axis(1, d.y))
    }

    /// Wraps a position into [lo, hi) on periodic axes.
    #[inline]
    pub fn wrap(&self, mut x: Vec2) -> Vec2 {
        let len = self.length();
        for a in 0..2 {
            if self.periodic[a] {
                let mut s = (x[a] - self.lo[a]).rem_euclid(len[a]);
                if s >= len[a] {
                    s -= len[a];
                }
                x[a] = self.lo[a] + s;
            }
        }
        x
    }
}
