//! rispa-core's Riccati, Lyapunov and Sylvester solvers through the public
//! API: one test binary, a module per area. It depends on rispa-core alone,
//! so a change to the core (a mutant of `scripts/mutants.sh riccati-solvers`,
//! say) rebuilds this and nothing above it.

mod finite;
mod general;
mod reference;
mod solvers;
mod structure;
mod support;
