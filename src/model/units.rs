//! Physical scales: the one place where non-dimensional numbers become physical ones.
//!
//! With particle radius R (m), mass m (kg) and normal stiffness kn (N/m):
//! w = what * sqrt(kn/m) (rad/s), f = w / (2 pi) (Hz), k = (R k) / R (1/m),
//! khat = 2 R k / pi (eq. 4-12).

use crate::error::{Error, Result};

/// Length, mass and stiffness scales of a physical model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Scales {
    /// Particle radius R (m).
    pub length: f64,
    /// Particle mass m (kg).
    pub mass: f64,
    /// Normal contact stiffness kn (N/m).
    pub stiffness: f64,
}

impl Scales {
    pub fn new(radius: f64, mass: f64, kn: f64) -> Result<Self> {
        for (field, v) in [("radius", radius), ("mass", mass), ("kn", kn)] {
            if !v.is_finite() || v <= 0.0 {
                return Err(Error::invalid(field, v, "must be a finite number > 0"));
            }
        }
        Ok(Self {
            length: radius,
            mass,
            stiffness: kn,
        })
    }

    /// Mass of a solid sphere of the given radius and density.
    pub fn sphere_mass(radius: f64, density: f64) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) * density
    }

    /// Time scale sqrt(m / kn) (s): w (rad/s) = what / time.
    pub fn time(&self) -> f64 {
        (self.mass / self.stiffness).sqrt()
    }

    /// what -> w (rad/s).
    pub fn omega(&self, omega_hat: f64) -> f64 {
        omega_hat / self.time()
    }

    /// w (rad/s) -> what.
    pub fn omega_hat(&self, omega: f64) -> f64 {
        omega * self.time()
    }

    /// R k -> k (1/m).
    pub fn wavenumber(&self, rk: f64) -> f64 {
        rk / self.length
    }
}

/// khat = 2 R k / pi (eq. 4-12).
pub fn khat_from_rk(rk: f64) -> f64 {
    2.0 * rk / std::f64::consts::PI
}

/// R k = pi khat / 2.
pub fn rk_from_khat(khat: f64) -> f64 {
    std::f64::consts::PI * khat / 2.0
}
