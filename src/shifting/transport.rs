//! The transport-velocity laws v0(v, ∇C) used inside the right-hand side (method.md §2.5): v0 = v
//! (with IIPS, which moves the particles after a step instead: [`super::pass`]) or Oger's
//! explicit shifting.

use crate::Vec2;

/// How the transport velocity v0 is chosen (method.md §2.5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Transport {
    /// v0 = v.
    Lagrangian,
    /// Oger et al. (2016) explicit shifting, (S-11) with d_char = 2h, U_char = U_ref and the cap
    /// 0.25 |v_i|: δv_i = −U_ref 2h ∇C_i.
    Oger2016 { u_ref: f64, h: f64 },
}

impl Transport {
    /// v0_i from v_i and ∇C_i.
    #[inline]
    pub fn transport_velocity(&self, v: Vec2, grad_c: Vec2) -> Vec2 {
        match *self {
            Transport::Lagrangian => v,
            Transport::Oger2016 { u_ref, h } => {
                let mut dv = grad_c * (-u_ref * 2.0 * h);
                let cap = 0.25 * v.norm();
                let n = dv.norm();
                if n > cap {
                    dv *= if n > 0.0 { cap / n } else { 0.0 };
                }
                v + dv
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn oger_cap_and_direction() {
        let t = Transport::Oger2016 { u_ref: 1.0, h: 0.1 };
        let v = Vec2::new(1.0, 0.0);
        // small ∇C: δv = −0.2 ∇C, against the gradient of the concentration
        let v0 = t.transport_velocity(v, Vec2::new(0.0, 0.5));
        assert!((v0 - Vec2::new(1.0, -0.1)).norm() < 1e-15);
        // large ∇C: capped at 0.25 |v|
        let v0 = t.transport_velocity(v, Vec2::new(0.0, 50.0));
        assert!(((v0 - v).norm() - 0.25).abs() < 1e-15);
        assert_eq!(Transport::Lagrangian.transport_velocity(v, Vec2::new(3.0, 1.0)), v);
    }
}
