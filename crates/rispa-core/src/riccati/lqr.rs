//! The LQR design request in python-control's terms: continuous or discrete
//! time, a cross weight, and integral action on chosen outputs.

use super::problem::{Equation, Problem, RiccatiOptions, RiccatiSolution};
use crate::error::{Error, Result};
use nalgebra::DMatrix;

/// A linear-quadratic regulator design: what python-control's `lqr` and `dlqr`
/// take. [`LqrProblem::solve`] returns the Riccati solution of the (possibly
/// augmented) system, with its gain $K$ for $u = -K\begin{bmatrix}x\\\\ z\end{bmatrix}$.
///
/// With `integral_action` $= C$ ($k \times n$), the states are augmented with
/// $k$ integrators of $Cx$: $\dot z = Cx$ in continuous time,
/// $z_{k+1} = z_k + Cx_k$ in discrete time, i.e.
/// $A_a = \begin{bmatrix}A & 0\\\\ C & 0\end{bmatrix}$ (discrete:
/// $\begin{bmatrix}A & 0\\\\ C & I\end{bmatrix}$), $B_a = \begin{bmatrix}B\\\\ 0\end{bmatrix}$;
/// Q (and N) are then of the augmented size $(n + k)$.
///
/// # Examples
/// ```
/// use nalgebra::{dmatrix, DMatrix};
/// use rispa_core::riccati::{LqrProblem, RiccatiOptions};
/// // A mass (x, ẋ) with integral action on its position.
/// let (a, b) = (dmatrix![0.0, 1.0; 0.0, -1.0], dmatrix![0.0; 1.0]);
/// let c = dmatrix![1.0, 0.0];
/// let (q, r) = (DMatrix::identity(3, 3), dmatrix![1.0]);
/// let sol = LqrProblem { integral_action: Some(&c), ..LqrProblem::new(&a, &b, &q, &r) }.solve()?;
/// assert_eq!(sol.gain.shape(), (1, 3));
/// assert!(sol.closed_loop_eigenvalues.iter().all(|e| e.re < 0.0));
/// # Ok::<(), rispa_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct LqrProblem<'a> {
    /// State matrix A (n×n).
    pub a: &'a DMatrix<f64>,
    /// Input matrix B (n×m).
    pub b: &'a DMatrix<f64>,
    /// State weight Q ((n + k)×(n + k) with k integrators).
    pub q: &'a DMatrix<f64>,
    /// Input weight R (m×m).
    pub r: &'a DMatrix<f64>,
    /// Cross weight N ((n + k)×m), default zero.
    pub n: Option<&'a DMatrix<f64>>,
    /// python-control's `integral_action`: the k×n matrix C whose outputs Cx
    /// are integrated (default none).
    pub integral_action: Option<&'a DMatrix<f64>>,
    /// Discrete time (`dlqr`, the DARE) instead of continuous (`lqr`, the CARE).
    pub discrete: bool,
    /// Solver settings.
    pub options: RiccatiOptions,
}

impl<'a> LqrProblem<'a> {
    /// A continuous-time design without cross weight or integral action, with
    /// the default options.
    pub fn new(
        a: &'a DMatrix<f64>,
        b: &'a DMatrix<f64>,
        q: &'a DMatrix<f64>,
        r: &'a DMatrix<f64>,
    ) -> Self {
        LqrProblem {
            a,
            b,
            q,
            r,
            n: None,
            integral_action: None,
            discrete: false,
            options: RiccatiOptions::default(),
        }
    }

    /// The (augmented) A and B the Riccati equation is solved for.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `integral_action` does not have one
    /// column per state, or A and B do not fit.
    pub fn system(&self) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
        let (a, b) = (self.a, self.b);
        let n = a.nrows();
        if !a.is_square() || b.nrows() != n {
            // The solver names the exact problem.
            return Ok((a.clone(), b.clone()));
        }
        let Some(c) = self.integral_action else {
            return Ok((a.clone(), b.clone()));
        };
        if c.ncols() != n || c.nrows() == 0 {
            return Err(Error::dimension(
                "integral_action",
                format!("k×{n} (one column per state, at least one row)"),
                format!("{}×{}", c.nrows(), c.ncols()),
            ));
        }
        let k = c.nrows();
        let mut aa = DMatrix::zeros(n + k, n + k);
        aa.view_mut((0, 0), (n, n)).copy_from(a);
        aa.view_mut((n, 0), (k, n)).copy_from(c);
        if self.discrete {
            aa.view_mut((n, n), (k, k)).fill_with_identity();
        }
        let mut bb = DMatrix::zeros(n + k, b.ncols());
        bb.view_mut((0, 0), (n, b.ncols())).copy_from(b);
        Ok((aa, bb))
    }

    /// Solves the CARE (or DARE) of the design; the cross term is named `n`
    /// in messages.
    ///
    /// # Errors
    /// As [`super::care`] / [`super::dare`] for the (augmented) data, and
    /// [`Error::DimensionMismatch`] for a bad `integral_action`.
    pub fn solve(&self) -> Result<RiccatiSolution> {
        let (a, b) = self.system()?;
        let equation = if self.discrete {
            Equation::Dare
        } else {
            Equation::Care
        };
        Problem::new(equation, &a, &b, self.q, self.r)
            .with_s(self.n)
            .solve_named("n", &self.options)
    }

    /// Whether the cost $\begin{bmatrix}Q & N\\\\ N^\mathsf{T} & R\end{bmatrix}$ is
    /// positive semidefinite, which the LQR's optimality needs (the Riccati
    /// equation does not: it is solved either way).
    pub fn cost_is_convex(&self) -> bool {
        let shapes_fit = self.q.is_square()
            && self.r.is_square()
            && self
                .n
                .is_none_or(|n| n.shape() == (self.q.nrows(), self.r.nrows()));
        shapes_fit && super::checks::weight_is_psd(self.q, self.r, self.n)
    }
}
