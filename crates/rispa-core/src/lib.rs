//! The RiSPA model, its Riccati solvers, LQR, integrators and scenarios. No I/O.
//!
//! # The model
//! A ring of $n$ soft pneumatic actuators (SPAs), each a mass-spring-damper
//! pushing radially inward:
//!
//! - state $x = [q_1 \dots q_n, \dot q_1 \dots \dot q_n]$: tip displacement
//!   inward from the relaxed soft layer (m) and its velocity (m/s);
//! - input $u = [p_1 \dots p_n]$: gauge pressure of each SPA (Pa);
//! - output $y = q$ (m); occlusion ratio $\varepsilon_i = q_i / R_0$.
//!
//! $\dot x = Ax + Bu + w$ ([`model::RingModel`]), controlled by LQR
//! ([`control`]) from the continuous algebraic Riccati equation
//! ([`riccati::care`]), simulated exactly by its zero-order hold
//! ([`discretize`], [`simulate`]; RK4 for nonlinear maps). Everything is SI;
//! mm, kPa and percent appear only at the edges ([`units`]).
//!
//! # Examples
//! ```
//! use rispa_core::{control::LqrDesign, model::RingModel, params::RingParams};
//! use rispa_core::{scenario::Scenario, simulate::{simulate, SimulationOptions}};
//!
//! let model = RingModel::new(RingParams::paper(5)?)?;
//! let design = LqrDesign::new(&model)?;
//! let run = simulate(&model, &design, &Scenario::Symmetric { occlusion: 0.8 }, &SimulationOptions::default())?;
//! let last = run.trajectory.samples.last().unwrap();
//! assert!((last.occlusion[0] - 0.8).abs() < 0.005);
//! # Ok::<(), rispa_core::Error>(())
//! ```
pub mod analysis;
pub mod choice;
pub mod closed_loop;
pub mod control;
pub mod controller;
pub mod defaults;
pub mod design;
pub mod discretize;
pub mod error;
pub mod generate;
pub mod geometry;
pub mod identity;
pub mod integrate;
pub mod linalg;
pub mod lyapunov;
pub mod model;
pub mod params;
pub mod riccati;
pub mod scenario;
pub mod simulate;
pub mod static_map;
pub mod trajectory;
pub mod units;
pub mod valve;

pub use error::{Error, Result};
