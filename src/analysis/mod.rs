//! Analysis of computed modes: Bloch projection of finite modes, validation of the finite
//! block against the unit cell, and the time-domain check of the equations of motion.

pub mod projection;
pub mod time_domain;
pub mod tradeoff;
pub mod validate;
