//! Tait equation of state (method.md §2.1, (S-4)).

use crate::lanes::{Real, F4, LANES};

/// p(ρ) = (ρ0 c0²/γ)[(ρ/ρ0)^γ − 1] + p0,  c(ρ) = c0 (ρ/ρ0)^((γ−1)/2)   (S-4).
#[derive(Clone, Copy, Debug)]
pub struct Tait {
    pub rho0: f64,
    pub c0: f64,
    pub gamma: f64,
    pub p0: f64,
    b: f64,
    /// γ when it is an odd integer (γ = 7 in every case here): then p(ρ) and c(ρ) use powi.
    odd_gamma: Option<i32>,
}

/// The base of ρ(p) is clamped at this value: the cavitation limit of (S-4).
const CAVITATION_BASE: f64 = 1e-6;

/// a^n for n ≥ 0 by binary powering, multiplying in the order of compiler-rt's `__powidf2` (what
/// `f64::powi` calls for an exponent not known at compile time), so the result is the same to the
/// bit, but inlined: the out-of-line call was 2.5 % of an explicit Taylor–Green run.
/// Generic over [`Real`], so the four-lane form makes the same multiplications.
#[inline(always)]
fn powi<T: Real>(mut a: T, mut n: i32) -> T {
    debug_assert!(n >= 0);
    let mut r = T::splat(1.0);
    loop {
        if n & 1 == 1 {
            r = r * a;
        }
        n /= 2;
        if n == 0 {
            return r;
        }
        a = a * a;
    }
}

/// |x − 1| up to which [`root7`] replaces `powf` (beyond it |ρ/ρ0 − 1| > 2 %, twice what a
/// weakly compressible flow at Mach 0.1 reaches).
const ROOT7_RANGE: f64 = 0.15;

/// x^(1/7) for |x − 1| ≤ 0.15, within 2 ulp of `powf` (the test; ±1 ulp measured): the Taylor
/// series of (1 + e)^(1/7) to e⁴ (relative error ε < 2e-6 at |e| = 0.15, 7e-9 at 0.05), then one
/// Halley step for y⁷ = x, y ← y (8x + 6y⁷)/(6x + 8y⁷) = y + 2y (x − y⁷)/(6x + 8y⁷), whose error
/// is 4ε³ + rounding.
/// About a tenth of the instructions of glibc's `pow` (callgrind), which was a fifth of an explicit
/// run's time: ρ(p*) is evaluated once per pair and stage.
#[inline(always)]
fn root7<T: Real>(x: T) -> T {
    let c = T::splat;
    let e = x - c(1.0);
    // (1/7)(1/7 − 1)…/k!: 1/7, −3/49, 13/343, −65/2401
    let y = c(1.0) + e * (c(1.0 / 7.0) + e * (c(-3.0 / 49.0) + e * (c(13.0 / 343.0) + e * c(-65.0 / 2401.0))));
    let y7 = powi(y, 7);
    // as a correction to y: its own rounding error is ~ε of a term ~ε, y's last bits stay exact
    y + c(2.0) * y * (x - y7) / (c(6.0) * x + c(8.0) * y7)
}

impl Tait {
    pub fn new(rho0: f64, c0: f64, gamma: f64, p0: f64) -> Self {
        Self {
            rho0,
            c0,
            gamma,
            p0,
            b: rho0 * c0 * c0 / gamma,
            odd_gamma: (gamma.fract() == 0.0 && (1.0..=15.0).contains(&gamma) && (gamma as i32) % 2 == 1)
                .then_some(gamma as i32),
        }
    }
    #[inline]
    pub fn pressure(&self, rho: f64) -> f64 {
        let r = rho / self.rho0;
        // γ = 7 as a constant: the same multiplications, unrolled at compile time
        let rg = match self.odd_gamma {
            Some(7) => powi(r, 7),
            Some(g) => powi(r, g),
            None => r.powf(self.gamma),
        };
        self.b * (rg - 1.0) + self.p0
    }
    #[inline]
    pub fn sound_speed(&self, rho: f64) -> f64 {
        let r = rho / self.rho0;
        let e = match self.odd_gamma {
            Some(7) => powi(r, 3),
            Some(g) => powi(r, (g - 1) / 2),
            None => r.powf(0.5 * (self.gamma - 1.0)),
        };
        self.c0 * e
    }
    /// ρ(p) = ρ0 [1 + (p − p0)/B]^(1/γ), base clamped at 1e-6 (cavitation).
    #[inline]
    pub fn density(&self, p: f64) -> f64 {
        let x = (1.0 + (p - self.p0) / self.b).max(CAVITATION_BASE);
        let root = match self.odd_gamma {
            Some(7) if (x - 1.0).abs() <= ROOT7_RANGE => root7(x),
            _ => x.powf(1.0 / self.gamma),
        };
        self.rho0 * root
    }

    /// [`Tait::pressure`] of four lanes, each lane's bits those of the scalar call.
    #[inline(always)]
    pub fn pressure4(&self, rho: F4) -> F4 {
        match self.odd_gamma {
            Some(7) => {
                let r = rho / self.rho0;
                self.b * (powi(r, 7) - 1.0) + self.p0
            }
            _ => rho.map(|a| self.pressure(a)),
        }
    }
    /// [`Tait::sound_speed`] of four lanes.
    #[inline(always)]
    pub fn sound_speed4(&self, rho: F4) -> F4 {
        match self.odd_gamma {
            Some(7) => self.c0 * powi(rho / self.rho0, 3),
            _ => rho.map(|a| self.sound_speed(a)),
        }
    }
    /// [`Tait::density`] of four lanes: the root of every lane, `powf` for a lane outside its range.
    #[inline(always)]
    pub fn density4(&self, p: F4) -> F4 {
        if self.odd_gamma != Some(7) {
            return p.map(|a| self.density(a));
        }
        let x = (1.0 + (p - self.p0) / self.b).max(F4::splat(CAVITATION_BASE));
        let mut root = root7(x);
        let outside = (x - 1.0).abs().gt(F4::splat(ROOT7_RANGE)).or(x.is_nan());
        if outside.any() {
            for k in 0..LANES {
                if outside.lane(k) {
                    root.0[k] = x.0[k].powf(1.0 / self.gamma);
                }
            }
        }
        self.rho0 * root
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inlined powi equals f64::powi with a runtime exponent to the bit.
    #[test]
    fn powi_matches_std() {
        let n = std::hint::black_box([0, 1, 2, 3, 6, 7, 15]);
        for a in [0.93, 0.9999871, 1.0, 1.0123456789, 1.31, 2.0e-3] {
            for &k in &n {
                assert_eq!(powi(a, k).to_bits(), std::hint::black_box(a).powi(k).to_bits(), "{a}^{k}");
            }
        }
    }
    /// root7 is within 2 ulp of x^(1/7) (checked against powf, itself within 1 ulp, and by
    /// the seventh power) over its whole range.
    #[test]
    fn root7_is_powf_to_2_ulp() {
        let mut worst = 0i64;
        for k in 0..=200_000 {
            let x = 1.0 - ROOT7_RANGE + 2.0 * ROOT7_RANGE * (k as f64 / 200_000.0);
            let (a, b) = (root7(x), x.powf(1.0 / 7.0));
            worst = worst.max((a.to_bits() as i64 - b.to_bits() as i64).abs());
            assert!((powi(a, 7) / x - 1.0).abs() < 2e-15, "{x} {a} {b} {}", powi(a, 7) / x - 1.0);
        }
        assert!(worst <= 2, "{worst} ulp");
    }
    #[test]
    fn inverse_and_sound_speed() {
        let e = Tait::new(1000.0, 12.0, 7.0, 0.0);
        for &rho in &[950.0, 1000.0, 1003.0, 1100.0] {
            let p = e.pressure(rho);
            assert!((e.density(p) - rho).abs() < 1e-10 * rho);
            // c² = dp/dρ, checked by central difference (relative 1e-7 from truncation)
            let d = 1e-4;
            let c2 = (e.pressure(rho + d) - e.pressure(rho - d)) / (2.0 * d);
            assert!((c2 / e.sound_speed(rho).powi(2) - 1.0).abs() < 1e-7);
        }
        assert_eq!(e.pressure(1000.0), 0.0);
        // the powi fast path agrees with powf
        let f = Tait::new(1000.0, 12.0, 7.000000001, 0.0);
        assert!((e.pressure(1010.0) / f.pressure(1010.0) - 1.0).abs() < 1e-7);
        assert!((e.sound_speed(990.0) / f.sound_speed(990.0) - 1.0).abs() < 1e-8);
    }

    /// Each lane of pressure4, sound_speed4 and density4 is the scalar call to the bit: in the
    /// root's range, outside it (powf), at cavitation, at NaN, and for a γ without the fast path.
    #[test]
    fn four_lanes_are_the_scalar_calls() {
        use crate::lanes::same_bits;
        for e in [
            Tait::new(1000.0, 12.0, 7.0, 0.0),
            Tait::new(998.0, 40.0, 7.0, 1.0e3),
            Tait::new(1000.0, 12.0, 7.000000001, 0.0),
        ] {
            let rho =
                [[950.0, 1000.0, 1003.3, 1100.0], [700.0, 1.0e-3, 1300.0, f64::NAN], [999.999, 1000.0001, 0.0, 5.0e4]];
            let p = [
                [e.pressure(960.0), e.p0, e.pressure(1040.0), e.pressure(1000.5)],
                [e.pressure(800.0), e.pressure(1200.0), -1.0e9, f64::NAN],
                [e.p0 - e.b * 0.15, e.p0 + e.b * 0.15, e.p0 - e.b * 0.1500001, e.p0 + e.b * 0.1500001],
            ];
            for (r4, p4) in rho.iter().zip(&p) {
                let (pr, c, d) = (e.pressure4(F4(*r4)), e.sound_speed4(F4(*r4)), e.density4(F4(*p4)));
                for k in 0..LANES {
                    assert!(same_bits(pr, k, e.pressure(r4[k])), "p({})", r4[k]);
                    assert!(same_bits(c, k, e.sound_speed(r4[k])), "c({})", r4[k]);
                    assert!(same_bits(d, k, e.density(p4[k])), "rho({})", p4[k]);
                }
            }
        }
    }
}
