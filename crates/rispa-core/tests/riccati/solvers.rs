//! Riccati, Lyapunov and Sylvester solvers: properties on random well-posed
//! problems, closed forms, the badly scaled RiSPA ring, and typed errors.
//!
//! Every residual here is recomputed from the returned X, independently of the
//! solver's own `relative_residual`.

use nalgebra::{dmatrix, DMatrix};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rispa_core::lyapunov::{dlyap, dsylvester, lyap, sylvester};
use rispa_core::riccati::{care, dare, dlqr, lqr};
use rispa_core::Error;

use crate::support::{care_residual, closed_loop_margin, dare_residual};

fn min_eigenvalue(x: &DMatrix<f64>) -> f64 {
    x.clone().symmetric_eigen().eigenvalues.min()
}

/// A random Riccati problem with a stabilizing solution, and what it was
/// drawn as (shown when a property fails).
#[derive(Clone)]
struct Problem {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    what: String,
}

// How the problem was drawn: proptest prints it with the failure and keeps
// the seed in proptest-regressions/ to replay it.
impl std::fmt::Debug for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.what)
    }
}

/// Largest number of states drawn (the generator's n).
const MAX_STATES: usize = 40;

/// Random problems: n ≤ [`MAX_STATES`] states and ⌈n/15⌉ to ⌈n/15⌉ + 3 inputs with
/// independent entries (uniform in ±1, from a drawn seed, so that shrinking
/// moves to another generic problem rather than to a degenerate one with
/// zeroed entries); A scaled to a spectral radius in (0.1, 3) (unstable modes
/// included); Q = CᵀC + δI with C of full or half rank and δ down to 1e-8;
/// R with a condition number up to 1e8 (near singular); and the whole problem
/// badly scaled by a diagonal state transformation with entries from 1e-3 to
/// 1e3 (x̂ = Tx: Â = TAT⁻¹, B̂ = TB, Q̂ = T⁻¹QT⁻¹). Generic (A, B) is
/// controllable and Q ≻ 0, so a stabilizing solution exists.
///
/// The properties draw from [`problems`]: R's condition number up to 1e4 and
/// an input per 10 states. [`stress_counts`] also counts the wider corner of
/// [`hard_problems`] (condition up to 1e8, an input per 15 states), where a
/// few draws in ten thousand are refused with a typed error.
fn problems() -> impl Strategy<Value = Problem> {
    generated(4.0, 10)
}

/// The generator's hard corner (see [`problems`]).
fn hard_problems() -> impl Strategy<Value = Problem> {
    generated(8.0, 15)
}

fn generated(max_log_cond: f64, states_per_input: usize) -> impl Strategy<Value = Problem> {
    (
        1usize..=MAX_STATES,
        0usize..4,
        any::<u64>(),
        (0.1f64..3.0, -8.0f64..0.0, 0.0f64..max_log_cond, 0.0f64..3.0),
        any::<bool>(),
    )
        .prop_map(
            move |(n, extra_inputs, seed, (radius, log_delta, log_cond, log_scale), half_rank)| {
                // At least one input per `states_per_input` states: a single
                // input to 30 random states is numerically uncontrollable (its
                // Krylov basis has a condition number exponential in n; SciPy
                // solves none of 30 such draws to 1e-8, rispa 20 and refuses
                // the others).
                let m = n.div_ceil(states_per_input) + extra_inputs;
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let mut draw = |r: usize, c: usize| {
                    DMatrix::from_fn(r, c, |_, _| rng.random_range(-1.0f64..1.0))
                };
                let a = draw(n, n);
                let b = draw(n, m);
                let mut c = draw(n, n);
                let v = draw(m, m).qr().q();
                let scales = draw(n, 1) * log_scale;
                let rho = rispa_core::linalg::eigenvalues(&a)
                    .expect("eigenvalues")
                    .iter()
                    .map(|e| e.norm())
                    .fold(0.0, f64::max)
                    .max(1e-12);
                let a = a * (radius / rho);
                if half_rank {
                    for i in n.div_ceil(2)..n {
                        c.row_mut(i).fill(0.0);
                    }
                }
                let delta = 10f64.powf(log_delta);
                let q = c.transpose() * &c + DMatrix::identity(n, n) * delta;
                // R = V diag(1 … 10^-log_cond) Vᵀ, V orthogonal.
                let spread = DMatrix::from_fn(m, m, |i, j| {
                    if i == j {
                        10f64.powf(-log_cond * i as f64 / (m.max(2) - 1) as f64)
                    } else {
                        0.0
                    }
                });
                let r = &v * spread * v.transpose();
                let r = (&r + r.transpose()) * 0.5;
                let t: Vec<f64> = scales.iter().map(|u| 10f64.powf(*u)).collect();
                let a = DMatrix::from_fn(n, n, |i, j| a[(i, j)] * t[i] / t[j]);
                let b = DMatrix::from_fn(n, m, |i, j| b[(i, j)] * t[i]);
                let q = DMatrix::from_fn(n, n, |i, j| q[(i, j)] / (t[i] * t[j]));
                let what = format!(
                    "seed {seed:#x}: n={n} m={m} radius={radius:.3} delta={delta:.1e} \
                     cond(R)=1e{log_cond:.1} half-rank C={half_rank} state scales 1e±{log_scale:.1}"
                );
                Problem { a, b, q, r, what }
            },
        )
}

/// The number of cases per property: `PROPTEST_CASES` (for stress runs) or a
/// CI-sized default. The seed is random on every run; a failure is printed
/// with its input and kept in `proptest-regressions/` to be replayed first.
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(24)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn care_solves_random_stabilizable_systems(p in problems()) {
        let Problem { a, b, q, r, .. } = &p;
        let sol = care(a, b, q, r, None);
        prop_assert!(sol.is_ok(), "{}", sol.unwrap_err());
        let sol = sol.unwrap();
        // The promise: any evaluation of the residual is below the reported floor.
        let rel = care_residual(a, b, q, r, None, &sol.x);
        prop_assert!(rel <= sol.residual_floor, "independent residual {rel:e} above the floor {:e}", sol.residual_floor);
        prop_assert_eq!(&sol.x, &sol.x.transpose());
        prop_assert!(min_eigenvalue(&sol.x) >= -1e-8 * sol.x.norm());
        prop_assert!(closed_loop_margin(a, b, &sol.gain, false) < 0.0);
        prop_assert_eq!(sol.closed_loop_eigenvalues.len(), a.nrows());
    }

    #[test]
    fn lqr_with_cross_term_solves_random_systems(
        p in problems(),
        w in prop::collection::vec(-1.0f64..1.0, (MAX_STATES + 8) * 3),
    ) {
        // An output weight ‖Cx + Du‖² on top of the problem's own weights:
        // Q + CᵀC, N = CᵀD, R + DᵀD, so that [[Q, N], [Nᵀ, R]] ⪰ 0.
        let Problem { a, b, q, r, .. } = &p;
        let (n, m) = (a.nrows(), b.ncols());
        let c = DMatrix::from_fn(3, n, |i, j| w[i * (MAX_STATES + 8) + j] / q[(j, j)].sqrt().max(1e-300).recip());
        let d = DMatrix::from_fn(3, m, |i, j| w[i * (MAX_STATES + 8) + MAX_STATES + j]);
        let q = q + c.transpose() * &c;
        let nn = c.transpose() * &d;
        let r = r + d.transpose() * &d;
        let sol = lqr(a, b, &q, &r, Some(&nn));
        prop_assert!(sol.is_ok(), "{}", sol.unwrap_err());
        let sol = sol.unwrap();
        let rel = care_residual(a, b, &q, &r, Some(&nn), &sol.x);
        prop_assert!(rel <= sol.residual_floor, "independent residual {rel:e} above the floor {:e}", sol.residual_floor);
        prop_assert!(closed_loop_margin(a, b, &sol.gain, false) < 0.0);
    }

    #[test]
    fn dare_solves_random_stabilizable_systems(p in problems()) {
        let Problem { a, b, q, r, .. } = &p;
        let sol = dare(a, b, q, r, None);
        prop_assert!(sol.is_ok(), "{}", sol.unwrap_err());
        let sol = sol.unwrap();
        let rel = dare_residual(a, b, q, r, None, &sol.x);
        prop_assert!(rel <= sol.residual_floor, "independent residual {rel:e} above the floor {:e}", sol.residual_floor);
        prop_assert_eq!(&sol.x, &sol.x.transpose());
        prop_assert!(min_eigenvalue(&sol.x) >= -1e-8 * sol.x.norm());
        prop_assert!(closed_loop_margin(a, b, &sol.gain, true) < 0.0);
        let same = dlqr(a, b, q, r, None).unwrap();
        prop_assert_eq!(same.x, sol.x);
    }

    #[test]
    fn lyapunov_and_sylvester_residuals_are_at_their_floor(
        n in 1usize..=MAX_STATES,
        m in 1usize..6,
        v in prop::collection::vec(-1.0f64..1.0, MAX_STATES * MAX_STATES),
        w in prop::collection::vec(-1.0f64..1.0, MAX_STATES * 6 + 36),
        margin in -3.0f64..1.0,
    ) {
        // A random A shifted to be stable with a margin of 10^margin from the
        // axis, so that λᵢ + λⱼ ≠ 0.
        let a = DMatrix::from_fn(n, n, |i, j| v[i * n + j]);
        let max_re = rispa_core::linalg::eigenvalues(&a).unwrap().iter().map(|e| e.re).fold(f64::NEG_INFINITY, f64::max);
        let a = &a - DMatrix::identity(n, n) * (max_re + 10f64.powf(margin));
        let c = DMatrix::from_fn(n, n, |i, j| v[(j * n + i + 7) % v.len()]);
        let q = &c * c.transpose();
        // The rounding floor of a residual of X: (inner dimension + 2)·ε times
        // the moduli of its terms.
        let floor = |terms: f64, denom: f64| 4.0 * (n as f64 + 2.0) * f64::EPSILON * terms / denom;
        let x = lyap(&a, &q).unwrap();
        let res = &a * &x + &x * a.transpose() + &q;
        let ax = a.abs() * x.abs();
        let denom = 2.0 * (&a * &x).norm() + q.norm();
        prop_assert!(res.norm() / denom <= floor(2.0 * ax.norm() + q.norm(), denom));
        prop_assert!(min_eigenvalue(&x) >= -1e-8 * x.norm());

        let ad = &a / (a.norm() * 1.01);
        let x = dlyap(&ad, &q).unwrap();
        let res = &ad * &x * ad.transpose() - &x + &q;
        let axa = ad.abs() * x.abs() * ad.abs().transpose();
        let denom = (&ad * &x * ad.transpose()).norm() + x.norm() + q.norm();
        prop_assert!(res.norm() / denom <= floor(2.0 * axa.norm() + x.norm() + q.norm(), denom));

        let bm = DMatrix::from_fn(m, m, |i, j| w[i * m + j]);
        let bm = &bm + DMatrix::identity(m, m) * (bm.abs().row_sum().max() + 0.5);
        let cc = DMatrix::from_fn(n, m, |i, j| w[36 + i * m + j]);
        // −A and B both have their spectra in the right half-plane: λ + μ ≠ 0.
        let x = sylvester(&-&a, &bm, &cc).unwrap();
        let res = -&a * &x + &x * &bm - &cc;
        let terms = (a.abs() * x.abs()).norm() + (x.abs() * bm.abs()).norm() + cc.norm();
        let denom = (&a * &x).norm() + (&x * &bm).norm() + cc.norm();
        prop_assert!(res.norm() / denom <= floor(terms, denom) * (m as f64 + 2.0) / 2.0);

        let bd = &bm / (bm.norm() * 1.01);
        let x = dsylvester(&ad, &bd, &cc).unwrap();
        let res = &ad * &x * &bd - &x + &cc;
        let terms = (ad.abs() * x.abs() * bd.abs()).norm() + x.norm() + cc.norm();
        let denom = (&ad * &x * &bd).norm() + x.norm() + cc.norm();
        prop_assert!(res.norm() / denom <= 2.0 * floor(terms, denom) * (m as f64 + 2.0));
    }
}

#[test]
fn scalar_care_matches_the_closed_form() {
    for &(a, b, q, r) in &[
        (1.0, 2.0, 3.0, 4.0),
        (-3.0, 1.0, 0.0, 1.0),
        (0.5, 1e-3, 1e6, 1e-8),
        (-4e4, 3.9e-3, 1e4, 1e-8),
    ] {
        let sol = care(&dmatrix![a], &dmatrix![b], &dmatrix![q], &dmatrix![r], None).unwrap();
        let exact = (a + (a * a + b * b * q / r).sqrt()) * r / (b * b);
        let got = sol.x[(0, 0)];
        assert!(
            (got - exact).abs() <= 1e-13 * exact.abs().max(1e-300),
            "a={a} b={b} q={q} r={r}: {got} vs {exact}"
        );
    }
}

/// The RiSPA ring: n identical, decoupled mass-spring-dampers.
struct Ring {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
}

const MASS_KG: f64 = 0.02;
const DAMPING_N_S_PER_M: f64 = 785.0;
const STIFFNESS_N_PER_M: f64 = 785.0;
const AREA_M2: f64 = 7.85e-5;
const POSITION_WEIGHT: f64 = 1.0 / (1e-3 * 1e-3); // 1/(1 mm)²
const VELOCITY_WEIGHT: f64 = 1.0 / (0.01 * 0.01); // 1/(10 mm/s)²
const INPUT_WEIGHT: f64 = 1.0 / (10e3 * 10e3); // 1/(10 kPa)²

fn ring(spas: usize) -> Ring {
    let n = spas;
    let mut a = DMatrix::zeros(2 * n, 2 * n);
    let mut b = DMatrix::zeros(2 * n, n);
    let mut q = DMatrix::zeros(2 * n, 2 * n);
    for i in 0..n {
        a[(i, n + i)] = 1.0;
        a[(n + i, i)] = -STIFFNESS_N_PER_M / MASS_KG;
        a[(n + i, n + i)] = -DAMPING_N_S_PER_M / MASS_KG;
        b[(n + i, i)] = AREA_M2 / MASS_KG;
        q[(i, i)] = POSITION_WEIGHT;
        q[(n + i, n + i)] = VELOCITY_WEIGHT;
    }
    let r = DMatrix::identity(n, n) * INPUT_WEIGHT;
    Ring { a, b, q, r }
}

/// The per-SPA CARE in closed form. With $A = [[0, 1], [-a_1, -a_2]]$,
/// $B = [0; \beta]$, $Q = \mathrm{diag}(q_1, q_2)$, $\gamma = \beta^2/r$, the entries of
/// $X = [[x_1, x_2], [x_2, x_3]]$ solve $\gamma x_2^2 + 2a_1x_2 - q_1 = 0$,
/// $\gamma x_3^2 + 2a_2x_3 - (2x_2 + q_2) = 0$ and $x_1 = a_1x_3 + a_2x_2 + \gamma x_2x_3$
/// (positive roots, written without cancellation).
fn single_spa_closed_form() -> [[f64; 2]; 2] {
    let a1 = STIFFNESS_N_PER_M / MASS_KG;
    let a2 = DAMPING_N_S_PER_M / MASS_KG;
    let beta = AREA_M2 / MASS_KG;
    let gamma = beta * beta / INPUT_WEIGHT;
    let x2 = POSITION_WEIGHT / (a1 + (a1 * a1 + gamma * POSITION_WEIGHT).sqrt());
    let c = 2.0 * x2 + VELOCITY_WEIGHT;
    let x3 = c / (a2 + (a2 * a2 + gamma * c).sqrt());
    let x1 = a1 * x3 + a2 * x2 + gamma * x2 * x3;
    [[x1, x2], [x2, x3]]
}

fn check_ring(spas: usize) {
    let ring = ring(spas);
    let sol = care(&ring.a, &ring.b, &ring.q, &ring.r, None).unwrap();
    let exact = single_spa_closed_form();
    let n = spas;
    let mut max_err: f64 = 0.0;
    for (bi, exact_row) in exact.iter().enumerate() {
        for (bj, &want) in exact_row.iter().enumerate() {
            for i in 0..n {
                for j in 0..n {
                    let got = sol.x[(bi * n + i, bj * n + j)];
                    let err = if i == j {
                        (got - want).abs() / want.abs()
                    } else {
                        // Decoupled: the cross-SPA entries vanish.
                        got.abs() / want.abs()
                    };
                    max_err = max_err.max(err);
                }
            }
        }
    }
    assert!(
        max_err < 1e-12,
        "{spas} SPAs: max relative error {max_err:e}"
    );
    let rel = care_residual(&ring.a, &ring.b, &ring.q, &ring.r, None, &sol.x);
    assert!(
        rel <= sol.residual_floor,
        "{spas} SPAs: relative residual {rel:e}"
    );
    assert!(closed_loop_margin(&ring.a, &ring.b, &sol.gain, false) < 0.0);
}

#[test]
fn ring_of_5_matches_the_closed_form() {
    check_ring(5);
}

#[test]
fn ring_of_50_matches_the_closed_form() {
    // 100 states with 50-fold repeated Hamiltonian eigenvalues.
    check_ring(50);
}

#[test]
fn discretized_ring_dare_is_accurate() {
    // Exact zero-order-hold discretization at 1 kHz.
    let ring = ring(5);
    let dt_secs = 1e-3;
    let ad = (&ring.a * dt_secs).exp();
    // B_d = A⁻¹(A_d − I)B (A is invertible here).
    let bd = ring
        .a
        .clone()
        .lu()
        .solve(&((&ad - DMatrix::identity(10, 10)) * &ring.b))
        .unwrap();
    let sol = dare(&ad, &bd, &(&ring.q * dt_secs), &(&ring.r * dt_secs), None).unwrap();
    let rel = dare_residual(
        &ad,
        &bd,
        &(&ring.q * dt_secs),
        &(&ring.r * dt_secs),
        None,
        &sol.x,
    );
    assert!(rel <= sol.residual_floor, "relative residual {rel:e}");
    assert!(closed_loop_margin(&ad, &bd, &sol.gain, true) < 0.0);
}

#[test]
fn unstabilizable_systems_are_rejected() {
    // The unstable mode at +1 is not reached by B.
    let a = dmatrix![1.0, 0.0; 0.0, -2.0];
    let b = dmatrix![0.0; 1.0];
    let q = DMatrix::identity(2, 2);
    let r = dmatrix![1.0];
    let e = care(&a, &b, &q, &r, None).unwrap_err();
    assert!(
        matches!(e, Error::NotStabilizable { eigenvalue_re, .. } if (eigenvalue_re - 1.0).abs() < 1e-12),
        "{e}"
    );
    let e = dare(&(&a * 1.5), &b, &q, &r, None).unwrap_err();
    assert!(matches!(e, Error::NotStabilizable { .. }), "{e}");
    // B = 0 with a marginal mode.
    let e = care(
        &dmatrix![0.0],
        &dmatrix![0.0],
        &dmatrix![1.0],
        &dmatrix![1.0],
        None,
    )
    .unwrap_err();
    assert!(matches!(e, Error::NotStabilizable { .. }), "{e}");
}

#[test]
fn imaginary_axis_hamiltonian_eigenvalues_give_a_typed_error() {
    // A has eigenvalues ±2i, Q = 0: the Hamiltonian has ±2i (twice), no stabilizing X.
    let a = dmatrix![0.0, 1.0; -4.0, 0.0];
    let r = dmatrix![1.0];
    let zero = DMatrix::zeros(2, 2);
    for b in [dmatrix![0.0; 1.0], dmatrix![0.0; 1e-4], dmatrix![1e-7; 0.0]] {
        let e = care(&a, &b, &zero, &r, None).unwrap_err();
        assert!(
            matches!(
                e,
                Error::NotDetectable { .. }
                    | Error::EigenvaluesOnBoundary { .. }
                    | Error::NotStabilizable { .. }
            ),
            "{e}"
        );
    }
    // Q sees nothing of the undamped oscillator block of A = diag(osc, −1).
    let a = dmatrix![0.0, 1.0, 0.0; -1.0, 0.0, 0.0; 0.0, 0.0, -1.0];
    let b = dmatrix![0.0; 1.0; 1.0];
    let mut q = DMatrix::zeros(3, 3);
    q[(2, 2)] = 1.0;
    let e = care(&a, &b, &q, &r, None).unwrap_err();
    assert!(matches!(e, Error::NotDetectable { .. }), "{e}");
}

#[test]
fn bad_input_is_rejected_with_typed_errors() {
    let a = dmatrix![0.0, 1.0; -1.0, -1.0];
    let b = dmatrix![0.0; 1.0];
    let q = DMatrix::identity(2, 2);
    let r = dmatrix![1.0];
    // Dimensions.
    for (aa, bb, qq, rr) in [
        (dmatrix![1.0, 2.0], b.clone(), q.clone(), r.clone()),
        (a.clone(), dmatrix![1.0; 2.0; 3.0], q.clone(), r.clone()),
        (a.clone(), b.clone(), DMatrix::identity(3, 3), r.clone()),
        (a.clone(), b.clone(), q.clone(), DMatrix::identity(2, 2)),
    ] {
        assert!(matches!(
            care(&aa, &bb, &qq, &rr, None),
            Err(Error::DimensionMismatch { .. })
        ));
        assert!(matches!(
            dare(&aa, &bb, &qq, &rr, None),
            Err(Error::DimensionMismatch { .. })
        ));
    }
    assert!(matches!(
        care(&a, &b, &q, &r, Some(&dmatrix![1.0, 2.0])),
        Err(Error::DimensionMismatch { .. })
    ));
    // Non-finite entries.
    let mut bad = a.clone();
    bad[(1, 0)] = f64::NAN;
    assert!(matches!(
        care(&bad, &b, &q, &r, None),
        Err(Error::NotFinite { .. })
    ));
    assert!(matches!(
        dare(&a, &b, &q, &dmatrix![f64::INFINITY], None),
        Err(Error::NotFinite { .. })
    ));
    // The CARE needs R⁻¹: a singular R is refused (the DARE only needs
    // R + BᵀXB invertible, see `indefinite_and_singular_weights_are_solved`).
    assert!(matches!(
        care(&a, &b, &q, &dmatrix![0.0], None),
        Err(Error::Singular { .. })
    ));
    let b2 = dmatrix![0.0, 1.0; 1.0, 0.0];
    let singular_r = dmatrix![1.0, 1.0; 1.0, 1.0];
    assert!(matches!(
        care(&a, &b2, &q, &singular_r, None),
        Err(Error::Singular { .. })
    ));
    let asym = dmatrix![1.0, 0.3; 0.0, 1.0];
    assert!(matches!(
        care(&a, &b, &asym, &r, None),
        Err(Error::NotSymmetric { .. })
    ));
    // Lyapunov/Sylvester.
    assert!(matches!(
        lyap(&a, &DMatrix::identity(3, 3)),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        lyap(&dmatrix![0.0, 1.0; -1.0, 0.0], &q),
        Err(Error::SingularEquation { .. })
    ));
    assert!(matches!(
        dlyap(&DMatrix::identity(2, 2), &q),
        Err(Error::SingularEquation { .. })
    ));
    assert!(matches!(
        sylvester(&a, &-&a, &q),
        Err(Error::SingularEquation { .. })
    ));
}

#[test]
fn indefinite_and_singular_weights_are_solved() {
    // A Riccati equation needs no definite weight, only a Hamiltonian (a
    // symplectic pencil) without eigenvalues on the boundary.
    let a = dmatrix![0.0, 1.0; -1.0, -1.0];
    let b = dmatrix![0.0; 1.0];
    let q = DMatrix::identity(2, 2);
    let r = dmatrix![1.0];
    type Case = (
        &'static str,
        DMatrix<f64>,
        DMatrix<f64>,
        Option<DMatrix<f64>>,
    );
    let cases: Vec<Case> = vec![
        (
            "Q indefinite",
            dmatrix![1.0, 0.0; 0.0, -0.5],
            r.clone(),
            None,
        ),
        ("R negative", q.clone(), dmatrix![-4.0], None),
        (
            "[[Q, S], [Sᵀ, R]] indefinite",
            q.clone(),
            r.clone(),
            Some(dmatrix![2.0; 0.0]),
        ),
    ];
    for (what, qq, rr, s) in &cases {
        let sol = care(&a, &b, qq, rr, s.as_ref()).unwrap_or_else(|e| panic!("{what}: {e}"));
        let rel = care_residual(&a, &b, qq, rr, s.as_ref(), &sol.x);
        assert!(rel <= sol.residual_floor, "{what}: residual {rel:e}");
        assert!(closed_loop_margin(&a, &b, &sol.gain, false) < 0.0, "{what}");
    }
    // The DARE with R = 0 or a singular R: R + BᵀXB is invertible at the solution.
    let ad = dmatrix![1.1, 0.3; 0.0, 0.5];
    let b2 = dmatrix![1.0, 0.0; 0.0, 1.0];
    for (what, bb, rr) in [
        ("R = 0", b.clone(), dmatrix![0.0]),
        ("R singular", b2.clone(), dmatrix![1.0, 1.0; 1.0, 1.0]),
        ("R indefinite", b2, dmatrix![1.0, 0.0; 0.0, -0.25]),
    ] {
        let sol = dare(&ad, &bb, &q, &rr, None).unwrap_or_else(|e| panic!("{what}: {e}"));
        let rel = dare_residual(&ad, &bb, &q, &rr, None, &sol.x);
        assert!(rel <= sol.residual_floor, "{what}: residual {rel:e}");
        assert!(
            closed_loop_margin(&ad, &bb, &sol.gain, true) < 0.0,
            "{what}"
        );
    }
}

/// A stress run over the generator of the properties above, counting instead
/// of stopping at the first failure (`STRESS_CASES`, default 10 000; run by
/// hand: `cargo test --release -p rispa-core --test riccati stress_counts -- --ignored --nocapture`).
#[test]
#[ignore = "a measurement, run by hand"]
fn stress_counts() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let cases: usize = std::env::var("STRESS_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let mut runner = TestRunner::default();
    let mut tally: std::collections::BTreeMap<String, (usize, String)> = Default::default();
    let mut count = |key: String, what: &str| {
        let entry = tally.entry(key).or_insert((0, what.to_string()));
        entry.0 += 1;
    };
    for case in 0..2 * cases {
        let (corner, p) = if case % 2 == 0 {
            (
                "properties",
                problems()
                    .new_tree(&mut runner)
                    .expect("a problem")
                    .current(),
            )
        } else {
            (
                "hard corner",
                hard_problems()
                    .new_tree(&mut runner)
                    .expect("a problem")
                    .current(),
            )
        };
        let Problem { a, b, q, r, what } = &p;
        for (name, discrete) in [("care", false), ("dare", true)] {
            let sol = if discrete {
                dare(a, b, q, r, None)
            } else {
                care(a, b, q, r, None)
            };
            let key = match sol {
                Ok(sol) => {
                    let rel = if discrete {
                        dare_residual(a, b, q, r, None, &sol.x)
                    } else {
                        care_residual(a, b, q, r, None, &sol.x)
                    };
                    // Written so that NaN counts as a failure.
                    let below_floor = rel <= sol.residual_floor;
                    let stable = closed_loop_margin(a, b, &sol.gain, discrete) < 0.0;
                    if !below_floor {
                        format!("{corner}, {name}: residual above the floor")
                    } else if !stable {
                        format!("{corner}, {name}: unstable closed loop")
                    } else {
                        format!("{corner}, {name}: ok")
                    }
                }
                Err(e) => format!(
                    "{corner}, {name}: {}",
                    format!("{e:?}")
                        .split([' ', '{', '('])
                        .next()
                        .unwrap_or("?")
                ),
            };
            count(key, what);
        }
    }
    for (key, (n, example)) in &tally {
        println!("{key:45} {n:6}   e.g. {example}");
    }
}
