//! The relative residuals of [`super::RiccatiSolution::relative_residual`],
//! evaluated directly on the original data for any X.
//!
//! The solvers check their own answers on their own (scaled, factored) path;
//! these plain evaluations (an LU solve with $R$ or $R + B^\mathsf{H}XB$, no
//! scaling) check the transformed problems (descriptor, anti-stabilizing,
//! complex) on their original data, assemble the structured solutions from
//! their blocks, and are what the tests use to recompute a residual
//! independently of the solver that produced X, or to rate an X from another
//! solver (SciPy, slycot).

use super::problem::{Equation, Problem, RiccatiOptions, Scalar};
use crate::error::{Error, Result};
use nalgebra::DMatrix;

impl<T: Scalar> Problem<'_, T> {
    /// The relative residual of `x` (defined on
    /// [`super::RiccatiSolution::relative_residual`]), evaluated directly on
    /// this data (an LU solve, no scaling).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for shapes that do not fit together.
    pub fn relative_residual(&self, x: &DMatrix<T>) -> Result<f64> {
        self.check_shapes(x)?;
        Ok(relative_from_parts(&self.residual_parts(x), self.equation))
    }

    /// Squared Frobenius norms of the residual and of the terms of its
    /// relative-residual denominator: [`Problem::care_parts`] or
    /// [`Problem::dare_parts`].
    pub(crate) fn residual_parts(&self, x: &DMatrix<T>) -> Vec<f64> {
        match self.equation {
            Equation::Care => self.care_parts(x).to_vec(),
            Equation::Dare => self.dare_parts(x).to_vec(),
        }
    }

    /// The numerator $F$ of the gain $K = R^{-1}F$ (CARE: $F = B^\mathsf{H}XE + S^\mathsf{H}$)
    /// or $K = (R + B^\mathsf{H}XB)^{-1}F$ (DARE: $F = B^\mathsf{H}XA + S^\mathsf{H}$).
    pub(crate) fn gain_numerator(&self, x: &DMatrix<T>) -> DMatrix<T> {
        let bx = match (self.equation, self.e) {
            (Equation::Care, Some(e)) => self.b.adjoint() * (x * e),
            (Equation::Care, None) => self.b.adjoint() * x,
            (Equation::Dare, _) => self.b.adjoint() * x * self.a,
        };
        self.plus_cross(bx)
    }

    /// $F + S^\mathsf{H}$ ($F$ without a cross weight).
    fn plus_cross(&self, mut f: DMatrix<T>) -> DMatrix<T> {
        if let Some(s) = self.s {
            f += s.adjoint();
        }
        f
    }

    /// Squared Frobenius norms of the CARE residual
    /// $A^\mathsf{H}XE + E^\mathsf{H}XA - (E^\mathsf{H}XB + S)R^{-1}(B^\mathsf{H}XE + S^\mathsf{H}) + Q$
    /// and of the three terms of its relative-residual denominator
    /// ($Q$, $A^\mathsf{H}XE$, the quadratic term).
    fn care_parts(&self, x: &DMatrix<T>) -> [f64; 4] {
        let Problem { a, b, q, r, e, .. } = *self;
        let xe = match e {
            Some(e) => x * e,
            None => x.clone(),
        };
        // F = BᴴXE + Sᴴ (m×n), so the quadratic term is Fᴴ R⁻¹ F.
        let f = self.plus_cross(b.adjoint() * &xe);
        let quad = quadratic(&f, r.clone());
        let ax = a.adjoint() * &xe;
        let res = &ax + ax.adjoint() - &quad + q;
        [
            res.norm_squared(),
            q.norm_squared(),
            ax.norm_squared(),
            quad.norm_squared(),
        ]
    }

    /// Squared norms of the DARE residual
    /// $A^\mathsf{H}XA - E^\mathsf{H}XE - (A^\mathsf{H}XB + S)(R + B^\mathsf{H}XB)^{-1}(B^\mathsf{H}XA + S^\mathsf{H}) + Q$
    /// and its denominator terms ($Q$, $A^\mathsf{H}XA$, $E^\mathsf{H}XE$, the quadratic term).
    fn dare_parts(&self, x: &DMatrix<T>) -> [f64; 5] {
        let Problem { a, b, q, r, e, .. } = *self;
        let xa = x * a;
        let ata = a.adjoint() * &xa;
        let exe = match e {
            Some(e) => e.adjoint() * x * e,
            None => x.clone(),
        };
        let f = self.plus_cross(b.adjoint() * &xa);
        let quad = quadratic(&f, r + b.adjoint() * x * b);
        let res = &ata - &exe - &quad + q;
        [
            res.norm_squared(),
            q.norm_squared(),
            ata.norm_squared(),
            exe.norm_squared(),
            quad.norm_squared(),
        ]
    }

    fn check_shapes(&self, x: &DMatrix<T>) -> Result<()> {
        let Problem {
            a, b, q, r, s, e, ..
        } = *self;
        let (n, m) = (a.nrows(), b.ncols());
        let want = [
            ("a", a.shape(), (n, n)),
            ("b", b.shape(), (n, m)),
            ("q", q.shape(), (n, n)),
            ("r", r.shape(), (m, m)),
            ("x", x.shape(), (n, n)),
        ];
        for (what, got, expected) in want
            .into_iter()
            .chain(s.map(|s| ("s", s.shape(), (n, m))))
            .chain(e.map(|e| ("e", e.shape(), (n, n))))
        {
            if got != expected {
                return Err(Error::dimension(
                    what,
                    format!("{}×{}", expected.0, expected.1),
                    format!("{}×{}", got.0, got.1),
                ));
            }
        }
        Ok(())
    }
}

/// The quadratic term $F^\mathsf{H}M^{-1}F$ by an LU solve with `m`. A
/// singular M gives NaN, which fails every check.
fn quadratic<T: Scalar>(f: &DMatrix<T>, m: DMatrix<T>) -> DMatrix<T> {
    let mf = m
        .lu()
        .solve(f)
        .unwrap_or_else(|| f.map(|_| T::from_real(f64::NAN)));
    f.adjoint() * mf
}

/// The relative residual from summed squared parts (see
/// [`Problem::residual_parts`]).
pub(crate) fn relative_from_parts(parts: &[f64], equation: Equation) -> f64 {
    ratio(parts[0].sqrt(), denominator(parts, equation))
}

/// `residual / denom`, 0 for zero data (whose residual is zero too), and NaN
/// when the parts are (a singular R): NaN fails every check, where a
/// `denom > 0` test would have turned it into a residual of 0.
fn ratio(residual: f64, denom: f64) -> f64 {
    if denom == 0.0 {
        0.0
    } else {
        residual / denom
    }
}

/// How many rounding floors ([`super::RiccatiSolution::residual_floor`]) the
/// reported floor is above the worst-case evaluation error bound `F` that the
/// solvers' own computed residual must meet: the true residual of the
/// accepted X is then within 2F, and any other evaluation within 3F.
pub const FLOOR_MARGIN: f64 = 4.0;

/// Entrywise moduli.
fn abs<T: Scalar>(m: &DMatrix<T>) -> DMatrix<f64> {
    m.map(|v| v.modulus())
}

/// $\lVert M\rVert_F$ of a nonnegative product, through the blocked kernels.
fn prod(a: &DMatrix<f64>, ta: bool, b: &DMatrix<f64>) -> DMatrix<f64> {
    super::dense::product(a, ta, b, false)
}

/// Skeel's condition number $\lVert |M^{-1}||M| \rVert_\infty$ of a small square
/// matrix (∞ if it is singular).
pub(crate) fn skeel<T: Scalar>(m: &DMatrix<T>) -> f64 {
    match m.clone().try_inverse() {
        Some(inv) => {
            let p = abs(&inv) * abs(m);
            p.row_iter().map(|r| r.sum()).fold(0.0, f64::max)
        }
        None => f64::INFINITY,
    }
}

/// The worst-case error bound $F$ (absolute, Frobenius) of evaluating the CARE
/// residual of X in double precision, from the magnitudes of its terms:
/// $$F = \varepsilon\big(2(n_E + 2)(\lVert|A|^\mathsf{H}|X||E|\rVert + \lVert|K|^\mathsf{H}|B|^\mathsf{H}|X||E|\rVert) +
///   (m + 2)\,\kappa_S(R)\,\lVert|F|^\mathsf{H}|K|\rVert + 2\lVert Q\rVert\big),$$
/// $F = B^\mathsf{H}XE + S^\mathsf{H}$, $K = R^{-1}F$ (the gain), $\kappa_S$ Skeel's
/// condition number, $n_E = n$ ($2n$ with E): the rounding of each product
/// is at most its inner dimension times ε times the product of the moduli.
pub(crate) fn care_floor<T: Scalar>(
    problem: &Problem<'_, T>,
    x: &DMatrix<T>,
    f: &DMatrix<T>,
    gain: &DMatrix<T>,
    r_skeel: f64,
) -> f64 {
    let Problem { a, b, q, e, .. } = *problem;
    let (n, m) = (a.nrows() as f64, b.ncols() as f64);
    let x_abs = abs(x);
    let xe = match e {
        Some(e) => prod(&x_abs, false, &abs(e)),
        None => x_abs,
    };
    let ne = if e.is_some() { 2.0 * n } else { n };
    let k_abs = abs(gain);
    let t_a = prod(&abs(a), true, &xe).norm();
    let bxe = prod(&abs(b), true, &xe);
    let t_kbx = prod(&k_abs, true, &bxe).norm();
    let t_fk = prod(&abs(f), true, &k_abs).norm();
    f64::EPSILON * (2.0 * (ne + 2.0) * (t_a + t_kbx) + (m + 2.0) * r_skeel * t_fk + 2.0 * q.norm())
}

/// The worst-case error bound $F$ of evaluating the DARE residual of X, as
/// [`care_floor`]: with $F = B^\mathsf{H}XA + S^\mathsf{H}$, $M = R + B^\mathsf{H}XB$ and
/// $K = M^{-1}F$,
/// $$F = \varepsilon\big(2(n + 2)(\lVert|A|^\mathsf{H}|X||A|\rVert + \lVert|E|^\mathsf{H}|X||E|\rVert
///   + \lVert|K|^\mathsf{H}|B|^\mathsf{H}|X||A|\rVert) + (n + 2)\lVert|K|^\mathsf{H}(|B|^\mathsf{H}|X||B| + |R|)|K|\rVert
///   + (m + 2)\,\kappa_S(M)\,\lVert|F|^\mathsf{H}|K|\rVert + 2\lVert Q\rVert\big).$$
pub(crate) fn dare_floor<T: Scalar>(
    problem: &Problem<'_, T>,
    x: &DMatrix<T>,
    f: &DMatrix<T>,
    gain: &DMatrix<T>,
    m_skeel: f64,
) -> f64 {
    let Problem { a, b, q, r, e, .. } = *problem;
    let (n, m) = (a.nrows() as f64, b.ncols() as f64);
    let (x_abs, a_abs, b_abs) = (abs(x), abs(a), abs(b));
    let k_abs = abs(gain);
    let xa = prod(&x_abs, false, &a_abs);
    let t_axa = prod(&a_abs, true, &xa).norm();
    let t_exe = match e {
        Some(e) => {
            let e_abs = abs(e);
            prod(&e_abs, true, &prod(&x_abs, false, &e_abs)).norm()
        }
        None => x_abs.norm(),
    };
    let t_kbxa = prod(&k_abs, true, &prod(&b_abs, true, &xa)).norm();
    let bxb = prod(&b_abs, true, &prod(&x_abs, false, &b_abs)) + abs(r);
    let t_kmk = prod(&k_abs, true, &prod(&bxb, false, &k_abs)).norm();
    let t_fk = prod(&abs(f), true, &k_abs).norm();
    f64::EPSILON
        * (2.0 * (n + 2.0) * (t_axa + t_exe + t_kbxa)
            + (n + 2.0) * t_kmk
            + (m + 2.0) * m_skeel * t_fk
            + 2.0 * q.norm())
}

/// The worst-case evaluation error bound $F$ of the residual of X for the
/// equation of `problem`: [`care_floor`] or [`dare_floor`], `skeel` being
/// Skeel's condition number of R (CARE) or $R + B^\mathsf{H}XB$ (DARE).
pub(crate) fn rounding_floor<T: Scalar>(
    problem: &Problem<'_, T>,
    x: &DMatrix<T>,
    f: &DMatrix<T>,
    gain: &DMatrix<T>,
    skeel: f64,
) -> f64 {
    match problem.equation {
        Equation::Care => care_floor(problem, x, f, gain, skeel),
        Equation::Dare => dare_floor(problem, x, f, gain, skeel),
    }
}

/// The acceptance test of a solver's own residual `rel` (relative, with
/// denominator `denom`) against `options`: at most the tolerance and at most
/// `floor_factor` times the evaluation bound `floor_abs` (absolute). Returns
/// the reported [`super::RiccatiSolution::residual_floor`].
pub(crate) fn accept(
    what: &str,
    rel: f64,
    floor_abs: f64,
    denom: f64,
    options: &RiccatiOptions,
) -> Result<f64> {
    let bound = if denom > 0.0 { floor_abs / denom } else { 0.0 };
    if !(rel <= options.residual_tolerance) {
        return Err(Error::ResidualTooLarge {
            what: what.into(),
            residual: rel,
            tolerance: options.residual_tolerance,
        });
    }
    let allowed = options.floor_factor * bound;
    if !(rel <= allowed || rel == 0.0) {
        return Err(Error::ResidualTooLarge {
            what: format!("{what} (refinement stopped above its rounding floor)"),
            residual: rel,
            tolerance: allowed,
        });
    }
    Ok(FLOOR_MARGIN * bound)
}

/// The squared residual parts of one block (or frequency) of a structured
/// solve, with the square of its absolute rounding floor appended (from the
/// block's own relative floor), so that the parts of all blocks add up.
pub(crate) fn parts_with_floor(parts: &[f64], residual_floor: f64, equation: Equation) -> Vec<f64> {
    let denom = denominator(parts, equation);
    let floor_abs = residual_floor / FLOOR_MARGIN * denom;
    let mut out = parts.to_vec();
    out.push(floor_abs * floor_abs);
    out
}

/// The residual's denominator from squared parts (CARE: ‖Q‖ + 2‖AᵀX‖ + ‖quad‖;
/// DARE: the sum of the four norms).
pub(crate) fn denominator(parts: &[f64], equation: Equation) -> f64 {
    match equation {
        Equation::Care => parts[1].sqrt() + 2.0 * parts[2].sqrt() + parts[3].sqrt(),
        Equation::Dare => parts[1].sqrt() + parts[2].sqrt() + parts[3].sqrt() + parts[4].sqrt(),
    }
}

/// The acceptance of an assembled structured solution from the summed
/// [`parts_with_floor`]: returns its relative residual and residual floor.
pub(crate) fn accept_parts(
    what: &str,
    parts: &[f64],
    equation: Equation,
    options: &RiccatiOptions,
) -> Result<(f64, f64)> {
    let denom = denominator(parts, equation);
    let rel = ratio(parts[0].sqrt(), denom);
    let floor_abs = parts[parts.len() - 1].sqrt();
    let residual_floor = accept(what, rel, floor_abs, denom, options)?;
    Ok((rel, residual_floor))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::riccati::{care_residual, dare_residual};
    use nalgebra::Complex;
    use rand::Rng;
    use rand_chacha::ChaCha8Rng;

    fn draw(r: usize, c: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0))
    }

    fn relative_eq(got: f64, want: f64) -> bool {
        (got - want).abs() <= 1e-12 * want.abs()
    }

    #[test]
    fn relative_residuals_from_their_parts() {
        // CARE: ‖res‖ / (‖Q‖ + 2‖AᵀX‖ + ‖quad‖) = 3 / (2 + 2 + 4).
        let (care, dare) = (Equation::Care, Equation::Dare);
        assert_eq!(relative_from_parts(&[9.0, 4.0, 1.0, 16.0], care), 0.375);
        assert_eq!(relative_from_parts(&[9.0, 0.0, 0.0, 0.0], care), 0.0);
        // DARE: the four norms summed, 3 / (1 + 2 + 3 + 4).
        assert_eq!(relative_from_parts(&[9.0, 1.0, 4.0, 9.0, 16.0], dare), 0.3);
        assert_eq!(relative_from_parts(&[9.0, 0.0, 0.0, 0.0, 0.0], dare), 0.0);
        assert_eq!(denominator(&[9.0, 4.0, 1.0, 16.0], care), 8.0);
        assert_eq!(denominator(&[9.0, 1.0, 4.0, 9.0, 16.0], dare), 10.0);
    }

    /// Both residuals against their definitions, evaluated here with inverses
    /// (real and complex data, with a cross term and E).
    #[test]
    fn residuals_match_their_definitions() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        let (n, m) = (4, 2);
        let [a, b, q, s, e] =
            [(n, n), (n, m), (n, n), (n, m), (n, n)].map(|(r, c)| draw(r, c, &mut rng));
        let q = &q * q.transpose();
        let cr = draw(m, m, &mut rng);
        let r = &cr * cr.transpose() + DMatrix::identity(m, m);
        let x = draw(n, n, &mut rng);
        let x = &x * x.transpose();
        let ri = r.clone().try_inverse().unwrap();
        let f = b.transpose() * &x * &e + s.transpose();
        let res = a.transpose() * &x * &e + e.transpose() * &x * &a - f.transpose() * &ri * &f + &q;
        let denom =
            q.norm() + 2.0 * (a.transpose() * &x * &e).norm() + (f.transpose() * &ri * &f).norm();
        let got = care_residual(&a, &b, &q, &r, Some(&s), Some(&e), &x).unwrap();
        assert!(
            relative_eq(got, res.norm() / denom),
            "seed {seed}: CARE {got:e}"
        );
        let mi = (&r + b.transpose() * &x * &b).try_inverse().unwrap();
        let f = b.transpose() * &x * &a + s.transpose();
        let quad = f.transpose() * &mi * &f;
        let ata = a.transpose() * &x * &a;
        let exe = e.transpose() * &x * &e;
        let res = &ata - &exe - &quad + &q;
        let denom = q.norm() + ata.norm() + exe.norm() + quad.norm();
        let got = dare_residual(&a, &b, &q, &r, Some(&s), Some(&e), &x).unwrap();
        assert!(
            relative_eq(got, res.norm() / denom),
            "seed {seed}: DARE {got:e}"
        );
        // Complex data: the real data as complex numbers give the same residual.
        let c = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
        let got_c = dare_residual(
            &c(&a),
            &c(&b),
            &c(&q),
            &c(&r),
            Some(&c(&s)),
            Some(&c(&e)),
            &c(&x),
        )
        .unwrap();
        assert!(
            relative_eq(got_c, got),
            "seed {seed}: complex DARE {got_c:e}"
        );
        // A singular R (or R + BᵀXB) gives NaN, which fails every check.
        let zero = DMatrix::zeros(m, m);
        let singular = care_residual(&a, &b, &q, &zero, None, None, &x).unwrap();
        assert!(singular.is_nan(), "{singular}");
        assert!(
            dare_residual(&a, &DMatrix::zeros(n, m), &q, &zero, None, None, &x)
                .unwrap()
                .is_nan()
        );
        let err = care_residual(&a, &b, &q, &r, None, None, &DMatrix::zeros(n, n + 1)).unwrap_err();
        assert!(err.to_string().contains('x'), "{err}");
    }

    /// The floors against their formulas (module docs of care_floor and
    /// dare_floor), evaluated here with plain products of moduli.
    #[test]
    fn floors_match_their_formulas() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        let (n, m) = (5, 2);
        let eps = f64::EPSILON;
        let [a, b, q, e, x, f, k] = [(n, n), (n, m), (n, n), (n, n), (n, n), (m, n), (m, n)]
            .map(|(r, c)| draw(r, c, &mut rng));
        let r = draw(m, m, &mut rng);
        let abs = |m: &DMatrix<f64>| m.abs();
        let (n_f, m_f, skeel_r) = (n as f64, m as f64, 3.5);
        for with_e in [false, true] {
            let xe = if with_e { abs(&x) * abs(&e) } else { abs(&x) };
            let ne = if with_e { 2.0 * n_f } else { n_f };
            let t_a = (abs(&a).transpose() * &xe).norm();
            let t_kbx = (abs(&k).transpose() * abs(&b).transpose() * &xe).norm();
            let t_fk = (abs(&f).transpose() * abs(&k)).norm();
            let want = eps
                * (2.0 * (ne + 2.0) * (t_a + t_kbx)
                    + (m_f + 2.0) * skeel_r * t_fk
                    + 2.0 * q.norm());
            let problem = Problem::new(Equation::Care, &a, &b, &q, &r).with_e(with_e.then_some(&e));
            let got = care_floor(&problem, &x, &f, &k, skeel_r);
            assert!(
                relative_eq(got, want),
                "seed {seed}, E {with_e}: CARE floor {got:e} vs {want:e}"
            );
            let xa = abs(&x) * abs(&a);
            let t_axa = (abs(&a).transpose() * &xa).norm();
            let t_exe = if with_e {
                (abs(&e).transpose() * abs(&x) * abs(&e)).norm()
            } else {
                x.norm()
            };
            let t_kbxa = (abs(&k).transpose() * abs(&b).transpose() * &xa).norm();
            let bxb = abs(&b).transpose() * abs(&x) * abs(&b) + abs(&r);
            let t_kmk = (abs(&k).transpose() * bxb * abs(&k)).norm();
            let want = eps
                * (2.0 * (n_f + 2.0) * (t_axa + t_exe + t_kbxa)
                    + (n_f + 2.0) * t_kmk
                    + (m_f + 2.0) * skeel_r * t_fk
                    + 2.0 * q.norm());
            let problem = Problem {
                equation: Equation::Dare,
                ..problem
            };
            let got = dare_floor(&problem, &x, &f, &k, skeel_r);
            assert!(
                relative_eq(got, want),
                "seed {seed}, E {with_e}: DARE floor {got:e} vs {want:e}"
            );
        }
        // Skeel's condition of diag(2, 1e-3) is 1; of [1 2; 3 4] it is
        // max row sum of |M⁻¹||M| = |[−2 1; 1.5 −0.5]|·[1 2; 3 4] → 7 (row 2: 3 / 4 ... ).
        assert_eq!(
            skeel(&DMatrix::from_diagonal(&nalgebra::dvector![2.0, 1e-3])),
            1.0
        );
        let m2 = nalgebra::dmatrix![1.0, 2.0; 3.0, 4.0];
        let want = (m2.clone().try_inverse().unwrap().abs() * m2.abs())
            .row_iter()
            .map(|r| r.sum())
            .fold(0.0, f64::max);
        assert!(relative_eq(skeel(&m2), want));
        assert_eq!(skeel(&DMatrix::<f64>::zeros(2, 2)), f64::INFINITY);
    }

    /// Acceptance: at most the tolerance and at most `floor_factor` floors;
    /// the floor reported is FLOOR_MARGIN evaluation bounds.
    #[test]
    fn acceptance_keeps_to_the_tolerance_and_the_floor() {
        let options = RiccatiOptions {
            floor_factor: 2.0,
            ..RiccatiOptions::default()
        };
        // Bound 1e-15 (1e-14 absolute over a denominator of 10).
        assert_eq!(
            accept("X", 2e-15, 1e-14, 10.0, &options).unwrap(),
            FLOOR_MARGIN * 1e-15
        );
        let err = accept("X", 2.1e-15, 1e-14, 10.0, &options)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("refinement stopped above its rounding floor"),
            "{err}"
        );
        let strict = RiccatiOptions {
            residual_tolerance: 1e-10,
            ..options
        };
        let err = accept("X", 2e-10, 1.0, 1.0, &strict)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("X") && !err.contains("rounding floor"),
            "{err}"
        );
        // A zero residual of zero data.
        assert_eq!(accept("X", 0.0, 0.0, 0.0, &options).unwrap(), 0.0);
        assert!(accept("X", f64::NAN, 1.0, 1.0, &options).is_err());
    }

    /// The floors of blocks travel with their parts: one block's parts give
    /// back its own residual and floor, and two blocks add up by squares.
    #[test]
    fn block_parts_add_up() {
        let options = RiccatiOptions::default();
        for (care, parts) in [
            (Equation::Care, vec![1e-30, 4.0, 1.0, 16.0]),
            (Equation::Dare, vec![1e-30, 1.0, 4.0, 9.0, 16.0]),
        ] {
            let denom = denominator(&parts, care);
            let floor = 4e-15;
            let with = parts_with_floor(&parts, floor, care);
            assert_eq!(with.len(), parts.len() + 1);
            assert!(relative_eq(
                with[parts.len()].sqrt(),
                floor / FLOOR_MARGIN * denom
            ));
            let (rel, got) = accept_parts("X", &with, care, &options).unwrap();
            assert!(relative_eq(rel, 1e-15 / denom), "{rel:e}");
            assert!(relative_eq(got, floor), "{got:e}");
            // Two equal blocks: every norm √2 times larger, the ratios kept.
            let twice: Vec<f64> = with.iter().map(|v| 2.0 * v).collect();
            let (rel2, got2) = accept_parts("X", &twice, care, &options).unwrap();
            assert!(relative_eq(rel2, rel) && relative_eq(got2, got));
        }
    }
}
