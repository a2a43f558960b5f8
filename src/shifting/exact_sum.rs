//! Sums of f64 that do not depend on the order of their terms: every term is added exactly into
//! a fixed-point integer (a long accumulator in base-2³² digits covering every finite double),
//! and the exact total is rounded once. Two accumulators add exactly too, so a sum split over
//! threads or over MPI ranks in any way is the same number to the bit. IIPS sums its reductions
//! this way (the dot products and norms of MINRES, the mean displacement), which is what makes
//! a run split over ranks give the serial run's bits (crate::distributed).
//!
//! A term costs a few integer operations (its exponent's high bits pick a u128 slot among
//! those of its sign, its mantissa, shifted by the low bits, is added into it; 3.4 ns here,
//! `cargo bench --bench iips -- sum_25600`, against 0.9 ns for a plain f64 sum); a slot holds
//! 2⁴³ terms, and the slots are spread into base-2³² digits only to merge or round. Non-finite
//! terms are summed apart in floating point (inf + inf = inf, inf − inf = NaN: the same in any
//! order) and override the finite total.

/// Digits of 32 bits of a total, at 2^(32k − 1075): the largest double times 2⁴³ terms needs
/// fewer than 68. A term's mantissa (< 2⁵³) is shifted by its exponent's low five bits into the
/// slot of its high bits (k < 64); a slot holds any u128, i.e. up to four digits.
const DIGITS: usize = 68;
/// Digits a set of slots spreads over before the top ones are folded back.
const SPREAD: usize = DIGITS + 3;

/// Sets of slots, half for the positive terms and half for the negative ones.
const SETS: usize = 4;

/// An exact sum of f64 terms ([`ExactSum::add`]), rounded to f64 by [`ExactSum::value`].
#[derive(Clone, Debug)]
pub struct ExactSum {
    /// Four sets of unsigned slots: the magnitudes of the positive terms (sets 0 and 2) and of
    /// the negative ones (1 and 3), consecutive terms alternating between the two pairs so that
    /// their additions do not wait for each other (eight sets were no faster). The total is
    /// Σ_k (a0_k − a1_k + a2_k − a3_k) 2^(32k − 1075). Each term adds less than 2⁸⁵ to one
    /// slot, so 2⁴³ terms fit.
    slots: [[u128; DIGITS]; SETS],
    flip: usize,
    /// Sum of the non-finite terms (0 when there were none).
    special: f64,
}

impl Default for ExactSum {
    fn default() -> Self {
        ExactSum { slots: [[0; DIGITS]; SETS], flip: 0, special: 0.0 }
    }
}

impl ExactSum {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `x` exactly.
    #[inline]
    pub fn add(&mut self, x: f64) {
        let b = x.to_bits();
        let e = ((b >> 52) & 0x7ff) as usize;
        if e == 0x7ff {
            self.special += x;
            return;
        }
        let frac = b & ((1u64 << 52) - 1);
        // |x| = m 2^(p − 1075), m < 2^53 (subnormals: no implicit bit, p = 1)
        let (m, p) = if e == 0 { (frac, 1) } else { (frac | (1u64 << 52), e) };
        let set = self.flip | (b >> 63) as usize;
        self.slots[set][p / 32] += (m as u128) << (p % 32);
        self.flip = (self.flip + 2) % SETS;
    }

    /// Adds another exact sum (exact, so the order of merging does not matter).
    pub fn merge(&mut self, other: &ExactSum) {
        let (d, special) = other.digits();
        let (mut mine, sp) = self.digits();
        mine.iter_mut().zip(d).for_each(|(a, b)| *a += b);
        *self = Self::from_digits(mine, sp + special);
    }

    /// The total as normalised digits in base 2³² (every digit but the top one in [0, 2³²),
    /// the total Σ_k d_k 2^(32k − 1075)), and the non-finite terms' sum: what a reduction over
    /// processes adds up digit by digit ([`ExactSum::from_digits`]).
    pub fn digits(&self) -> ([i64; DIGITS], f64) {
        // Σ_k slot_k 2^(32k), with slot_k < 2^128: spread each slot over four digits
        let mut d = [0i128; SPREAD];
        for (set, slots) in self.slots.iter().enumerate() {
            let sign = if set & 1 == 0 { 1 } else { -1 };
            for (k, &v) in slots.iter().enumerate() {
                for (j, part) in
                    [v as u32, (v >> 32) as u32, (v >> 64) as u32, (v >> 96) as u32].into_iter().enumerate()
                {
                    d[k + j] += sign * part as i128;
                }
            }
        }
        (normalised(d), self.special)
    }

    /// The sum of normalised accumulators whose digits were added up digit by digit (an
    /// all-reduce; no digit comes near overflow for any realistic number of them).
    pub fn from_digits(d: [i64; DIGITS], special: f64) -> Self {
        // back into slots: digit k at slot k, its magnitude in the set of its sign
        let mut s = ExactSum { special, ..Default::default() };
        for (k, v) in d.into_iter().enumerate() {
            s.slots[(v < 0) as usize][k] = v.unsigned_abs() as u128;
        }
        s
    }

    /// Several sums as words for a reduction over processes: their digits ([`ExactSum::digits`])
    /// one sum after another, and their non-finite parts. The words of several processes added
    /// up element by element are those of the totals ([`ExactSum::from_words`]).
    pub fn to_words(sums: &[ExactSum]) -> (Vec<i64>, Vec<f64>) {
        let mut d = Vec::with_capacity(sums.len() * DIGITS);
        let special = sums
            .iter()
            .map(|s| {
                let (digits, special) = s.digits();
                d.extend(digits);
                special
            })
            .collect();
        (d, special)
    }

    /// The sums of words added up over processes ([`ExactSum::to_words`]).
    pub fn from_words(d: &[i64], special: &[f64]) -> Vec<ExactSum> {
        d.chunks_exact(DIGITS)
            .zip(special)
            .map(|(c, &sp)| Self::from_digits(c.try_into().expect("whole sums"), sp))
            .collect()
    }

    /// The exact total, rounded to f64 (to nearest; a subnormal total may be rounded twice,
    /// which is still a function of the exact total alone).
    pub fn value(&self) -> f64 {
        if self.special != 0.0 || self.special.is_nan() {
            return self.special;
        }
        let (mut d, _) = self.digits();
        let negative = d[DIGITS - 1] < 0;
        if negative {
            let mut n = [0i128; SPREAD];
            n.iter_mut().zip(&d).for_each(|(a, &b)| *a = -(b as i128));
            d = normalised(n);
        }
        let Some(top) = (0..DIGITS).rev().find(|&k| d[k] != 0) else {
            return 0.0;
        };
        // the top three digits (at least 65 significant bits when top ≥ 2), the rest as a sticky bit
        let lo = top.saturating_sub(2);
        let mut m: u128 = 0;
        for k in (lo..=top).rev() {
            m = (m << 32) | d[k] as u32 as u128;
        }
        if d[..lo].iter().any(|&v| v != 0) {
            m |= 1;
        }
        let mag = scale2(m as f64, 32 * lo as i32 - 1075);
        if negative {
            -mag
        } else {
            mag
        }
    }
}

/// Carries propagated: every digit but the top one in [0, 2³²), the digits above the top one
/// folded into it (a total's sign extension).
fn normalised(mut d: [i128; SPREAD]) -> [i64; DIGITS] {
    for k in 0..SPREAD - 1 {
        let c = d[k] >> 32;
        d[k] -= c << 32;
        d[k + 1] += c;
    }
    let top = d[DIGITS - 1..].iter().rev().fold(0i128, |t, &v| (t << 32) + v);
    let mut out = [0i64; DIGITS];
    out.iter_mut().zip(&d).for_each(|(o, &v)| *o = v as i64);
    out[DIGITS - 1] = i64::try_from(top).expect("an exact sum within 2^41 terms of doubles");
    out
}

/// x 2^e in steps that stay within the normal range until the last one.
fn scale2(x: f64, e: i32) -> f64 {
    let pow = |e: i32| f64::from_bits(((e + 1023) as u64) << 52);
    let (mut v, mut e) = (x, e);
    while e < -1000 {
        v *= pow(-1000);
        e += 1000;
    }
    while e > 1000 {
        v *= pow(1000);
        e -= 1000;
    }
    v * pow(e)
}

impl FromIterator<f64> for ExactSum {
    /// The exact sum of the terms.
    fn from_iter<I: IntoIterator<Item = f64>>(terms: I) -> Self {
        let mut s = ExactSum::new();
        terms.into_iter().for_each(|x| s.add(x));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// Σ terms, exactly, then rounded.
    fn exact_sum(terms: impl Iterator<Item = f64>) -> f64 {
        terms.collect::<ExactSum>().value()
    }

    /// Exact for sums whose exact total is representable: integers, powers of two far apart.
    #[test]
    fn exact_where_the_total_is_representable() {
        assert_eq!(exact_sum([1e16, 1.0, -1e16].into_iter()), 1.0);
        assert_eq!(exact_sum([1e300, 1e-300, -1e300].into_iter()), 1e-300);
        assert_eq!(exact_sum([f64::MAX, f64::MAX, -f64::MAX].into_iter()), f64::MAX);
        let tiny = f64::from_bits(1); // the smallest subnormal
        assert_eq!(exact_sum([tiny, tiny, tiny].into_iter()), 3.0 * tiny);
        assert_eq!(exact_sum([-2.5, 0.5].into_iter()), -2.0);
        assert_eq!(exact_sum(std::iter::empty()), 0.0);
        assert_eq!(exact_sum([0.1, 0.2].into_iter()), 0.1 + 0.2); // one rounding: IEEE's
        assert!(exact_sum([1.0, f64::NAN].into_iter()).is_nan());
        assert_eq!(exact_sum([1.0, f64::INFINITY].into_iter()), f64::INFINITY);
        assert!(exact_sum([f64::INFINITY, f64::NEG_INFINITY].into_iter()).is_nan());
    }

    /// The same bits in any order and any split, and within one rounding of a compensated sum.
    #[test]
    fn any_order_and_split_gives_the_same_bits() {
        let mut rng = SplitMix64(7);
        let terms: Vec<f64> = (0..20_000).map(|k| rng.uniform_pm1() * 10f64.powi(k % 40 - 20)).collect();
        let forward = exact_sum(terms.iter().copied());
        let backward = exact_sum(terms.iter().rev().copied());
        assert_eq!(forward.to_bits(), backward.to_bits());
        // split into uneven parts, merged in another order
        let mut parts: Vec<ExactSum> = terms.chunks(3_331).map(|c| c.iter().copied().collect()).collect();
        parts.reverse();
        let mut total = ExactSum::new();
        parts.iter().for_each(|p| total.merge(p));
        assert_eq!(total.value().to_bits(), forward.to_bits());
        // digit-wise addition of normalised parts (what an MPI all-reduce does)
        let mut d = [0i64; DIGITS];
        for p in &parts {
            let (pd, _) = p.digits();
            d.iter_mut().zip(pd).for_each(|(a, b)| *a += b);
        }
        assert_eq!(ExactSum::from_digits(d, 0.0).value().to_bits(), forward.to_bits());
        // against a Neumaier-compensated sum (error ~ ε |total| + ε² Σ|x|)
        let (mut s, mut c) = (0.0f64, 0.0f64);
        for &x in &terms {
            let t = s + x;
            c += if s.abs() >= x.abs() { (s - t) + x } else { (x - t) + s };
            s = t;
        }
        let abs: f64 = terms.iter().map(|x| x.abs()).sum();
        assert!((forward - (s + c)).abs() <= 2.0 * f64::EPSILON * forward.abs() + 1e-30 * abs);
    }

    /// Large terms that cancel, in both slot sets, and a total past one slot's range.
    #[test]
    fn large_terms_stay_exact() {
        let mut s = ExactSum::new();
        for _ in 0..1000 {
            s.add(f64::MAX / 4.0);
        }
        for _ in 0..1000 {
            s.add(-f64::MAX / 4.0);
        }
        s.add(3.0);
        assert_eq!(s.value(), 3.0);
        let mut t = ExactSum::new();
        (0..8).for_each(|_| t.add(f64::MAX));
        (0..7).for_each(|_| t.add(-f64::MAX));
        assert_eq!(t.value(), f64::MAX);
        let (d, sp) = t.digits();
        assert_eq!(ExactSum::from_digits(d, sp).value(), f64::MAX);
    }
}
