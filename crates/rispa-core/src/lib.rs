//! The RiSPA model, its Riccati solvers, LQR, integrators and scenarios.
pub mod error;
pub mod riccati;
pub mod trajectory;
pub mod units;

pub use error::{Error, Result};
