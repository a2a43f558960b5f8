//! Taylor's (1966) free-streamline solution for a plane jet impinging normally on a flat plate
//! (method.md §11.3, (S-17), with the factor 2/π that the paper's Eq. (20) lacks):
//!
//! ```text
//! x/H = (4/π) [atanh(s) + atan(s)],   p/(ρU²) = (1 − s²)/2,   s = |u_wall|/U ∈ [0, 1)
//! ```
//!
//! H is the half-width of the jet. x/H(s) is monotone, so p(x) is found by bisection on s.

use std::f64::consts::PI;

/// x/H at which the wall speed is s·U.
pub fn x_over_h(s: f64) -> f64 {
    (4.0 / PI) * (s.atanh() + s.atan())
}

/// Wall speed |u_wall|/U at x/H (even in x).
pub fn wall_speed(x_over_h_: f64) -> f64 {
    let xh = x_over_h_.abs();
    if xh == 0.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0_f64, 1.0 - 1e-16);
    // 60 halvings of [0, 1) leave s to 1e-18, far below what p needs
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if x_over_h(mid) < xh {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Plate pressure p/(ρU²) at x/H.
pub fn pressure(x_over_h_: f64) -> f64 {
    let s = wall_speed(x_over_h_);
    0.5 * (1.0 - s * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table of method.md §11.3 (from shared/reference/taylor_jet.py), printed to 4 digits:
    /// agreement to 1e-4 (the table's rounding is ±5e-5).
    #[test]
    fn reproduces_the_method_table() {
        let table = [
            (0.0, 0.5000),
            (0.25, 0.4952),
            (0.5, 0.4807),
            (0.75, 0.4568),
            (1.0, 0.4236),
            (1.25, 0.3822),
            (1.5, 0.3344),
            (1.75, 0.2827),
            (2.0, 0.2306),
            (2.5, 0.1382),
            (3.0, 0.0738),
            (4.0, 0.0173),
        ];
        for (xh, p) in table {
            assert!((pressure(xh) - p).abs() < 1e-4, "x/H = {xh}: {} vs {p}", pressure(xh));
            assert_eq!(pressure(-xh), pressure(xh));
        }
    }

    /// Near the stagnation point p/(ρU²) ≈ ½ − (π²/128)(x/H)² (§11.3): at x/H = 0.05 the
    /// quartic remainder is O((x/H)⁴) ≈ 1e-6.
    #[test]
    fn stagnation_curvature() {
        let xh: f64 = 0.05;
        assert!((pressure(xh) - (0.5 - PI * PI / 128.0 * xh * xh)).abs() < 1e-6);
    }
}
