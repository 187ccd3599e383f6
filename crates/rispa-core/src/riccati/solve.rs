//! The one entry point of every real and complex Riccati solve:
//! [`Problem::solve`]. It validates, reduces E and the anti-stabilizing
//! solution away (`general.rs`), looks for structure (`structure.rs`) and
//! otherwise solves densely (`care.rs`, `dare.rs`), for the CARE and the
//! DARE alike.

use super::general;
use super::problem::{Problem, RiccatiOptions, RiccatiSolution};
use super::structure;
use crate::error::Result;
use num_complex::Complex64;

impl Problem<'_, f64> {
    /// Solves the problem for its stabilizing solution (with
    /// [`RiccatiOptions::stabilizing`] off, the anti-stabilizing one), checked
    /// on the data given.
    ///
    /// # Errors
    /// As [`super::care_generalized`] for the CARE and
    /// [`super::dare_generalized`] for the DARE.
    pub fn solve(&self, options: &RiccatiOptions) -> Result<RiccatiSolution> {
        self.solve_named("s", options)
    }

    /// [`Problem::solve`] with the cross term called `s_name` in messages
    /// (`"n"` for [`super::lqr`] and [`super::dlqr`]).
    pub(crate) fn solve_named(
        &self,
        s_name: &str,
        options: &RiccatiOptions,
    ) -> Result<RiccatiSolution> {
        options.validate()?;
        self.validate(s_name)?;
        general::solve_generalized(self, options, &|p, options| {
            structure::solve_detected(p, s_name, options)
        })
    }
}

impl Problem<'_, Complex64> {
    /// Solves the complex (Hermitian) problem through its real embedding of
    /// twice the size, checked on the complex data.
    ///
    /// # Errors
    /// As [`super::care_complex`] for the CARE and [`super::dare_complex`]
    /// for the DARE.
    pub fn solve(&self, options: &RiccatiOptions) -> Result<RiccatiSolution<Complex64>> {
        options.validate()?;
        general::solve_complex(self, options, &|p, options| p.solve(options))
    }
}
