//! The contact law of eq. 3-6 and the model the solvers see.
//!
//! Inside the solvers everything is non-dimensional: R = m = kn = 1, so that
//! kt = rK, dn = 2 zeta, dt = 2 zeta rD (eq. 4-11), frequencies are what = sqrt(m/kn) w and
//! wave vectors are R k (eq. 4-12). Physical parameters enter through [`ContactLaw::physical`]
//! and [`crate::model::units::Scales`].

use crate::error::{Error, Result};
use crate::model::lattice::Lattice;

/// Linear normal/tangential springs and dashpots of one contact (eq. 3-6), non-dimensional
/// (kn = 1, stiffnesses in units of kn, dashpots in units of sqrt(kn m)).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ContactLaw {
    pub kn: f64,
    pub kt: f64,
    pub dn: f64,
    pub dt: f64,
}

fn check(field: &'static str, v: f64, allow_zero: bool) -> Result<f64> {
    if !v.is_finite() {
        return Err(Error::invalid(field, v, "must be a finite number"));
    }
    if v < 0.0 || (!allow_zero && v == 0.0) {
        let want = if allow_zero {
            "must be >= 0"
        } else {
            "must be > 0"
        };
        return Err(Error::invalid(field, v, want));
    }
    Ok(v)
}

impl ContactLaw {
    /// From the non-dimensional parameters of eq. 4-11: damping factor zeta, stiffness ratio
    /// rK = kt/kn and damping ratio rD = dt/dn.
    pub fn nondimensional(zeta: f64, rk: f64, rd: f64) -> Result<Self> {
        let zeta = check("zeta", zeta, true)?;
        let rk = check("rk", rk, true)?;
        let rd = check("rd", rd, true)?;
        Ok(Self {
            kn: 1.0,
            kt: rk,
            dn: 2.0 * zeta,
            dt: 2.0 * zeta * rd,
        })
    }

    /// From physical kn, kt (N/m), dn, dt (N s/m) and the particle mass m (kg); converted to
    /// the non-dimensional law (kn = 1) here and nowhere else.
    pub fn physical(kn: f64, kt: f64, dn: f64, dt: f64, mass: f64) -> Result<Self> {
        let kn = check("kn", kn, false)?;
        let kt = check("kt", kt, true)?;
        let dn = check("dn", dn, true)?;
        let dt = check("dt", dt, true)?;
        let mass = check("mass", mass, false)?;
        let c = (kn * mass).sqrt();
        Ok(Self {
            kn: 1.0,
            kt: kt / kn,
            dn: dn / c,
            dt: dt / c,
        })
    }

    /// zeta = dn / (2 sqrt(kn m)) (eq. 4-11).
    pub fn zeta(&self) -> f64 {
        self.dn / (2.0 * self.kn.sqrt())
    }
    /// rK = kt / kn.
    pub fn rk(&self) -> f64 {
        self.kt / self.kn
    }
    /// rD = dt / dn (0 when there is no normal damping).
    pub fn rd(&self) -> f64 {
        if self.dn == 0.0 {
            0.0
        } else {
            self.dt / self.dn
        }
    }

    /// `Some(c)` when the damping is proportional, D = c K for every contact (dn kt = dt kn);
    /// this includes no damping (c = 0). Exact comparison: the fast path must be exact.
    pub fn proportional_factor(&self) -> Option<f64> {
        if self.dn * self.kt == self.dt * self.kn {
            Some(self.dn / self.kn)
        } else {
            None
        }
    }
}

/// A lattice of identical spheres with a contact law: what the Bloch solver needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub lattice: Lattice,
    pub law: ContactLaw,
    /// Moment-of-inertia factor Q of eq. 3-3 (2/5 for solid spheres).
    pub q: f64,
}

impl Model {
    pub fn new(lattice: Lattice, law: ContactLaw, q: f64) -> Result<Self> {
        let q = check("q", q, false)?;
        Ok(Self { lattice, law, q })
    }

    /// The diagonal of the generalised mass matrix of eq. 3-7 (m = 1): diag(1, 1, 1, Q, Q, Q).
    pub fn mass_diagonal(&self) -> [f64; 6] {
        [1.0, 1.0, 1.0, self.q, self.q, self.q]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn physical_and_nondimensional_agree() {
        let (kn, m) = (3.0e7_f64, 2.5e-6_f64);
        let zeta = 0.05;
        let dn = 2.0 * zeta * (kn * m).sqrt();
        let p = ContactLaw::physical(kn, 0.7 * kn, dn, 0.5 * dn, m).unwrap();
        let n = ContactLaw::nondimensional(zeta, 0.7, 0.5).unwrap();
        for (a, b) in [(p.kn, n.kn), (p.kt, n.kt), (p.dn, n.dn), (p.dt, n.dt)] {
            assert!(
                (a - b).abs() <= 4.0 * f64::EPSILON * b.abs().max(1e-300),
                "{a} vs {b}"
            );
        }
        assert!((p.zeta() - zeta).abs() < 1e-15);
    }

    #[test]
    fn bad_values_name_their_field() {
        let e = ContactLaw::nondimensional(-1.0, 1.0, 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("zeta"), "{e}");
        let e = ContactLaw::nondimensional(0.1, f64::NAN, 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("rk"), "{e}");
        let e = ContactLaw::physical(0.0, 1.0, 1.0, 1.0, 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("kn"), "{e}");
    }

    #[test]
    fn proportional_detection() {
        assert!(ContactLaw::nondimensional(0.05, 1.0, 1.0)
            .unwrap()
            .proportional_factor()
            .is_some());
        assert!(ContactLaw::nondimensional(0.0, 1.0, 0.3)
            .unwrap()
            .proportional_factor()
            .is_some());
        assert!(ContactLaw::nondimensional(0.05, 0.0, 0.0)
            .unwrap()
            .proportional_factor()
            .is_some());
        assert!(ContactLaw::nondimensional(0.05, 1.0, 0.5)
            .unwrap()
            .proportional_factor()
            .is_none());
    }
}
