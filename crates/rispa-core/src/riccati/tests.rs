//! Unit tests of the Riccati solvers.

use super::*;
use crate::error::Error;
use nalgebra::dmatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The largest real part of the closed loop A − BK, recomputed from the gain
/// (not the solver's own list of eigenvalues).
fn closed_loop_margin(a: &DMatrix<f64>, b: &DMatrix<f64>, k: &DMatrix<f64>) -> f64 {
    crate::linalg::eigenvalues(&(a - b * k))
        .unwrap()
        .iter()
        .map(|e| e.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn random(rows: usize, cols: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
    DMatrix::from_fn(rows, cols, |_, _| rng.random_range(-1.0..1.0))
}

/// The RiSPA ring of `n` identical decoupled mass-spring-dampers.
fn ring(n: usize) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let (m, c, k, g) = (0.02, 785.0, 785.0, 7.85e-5);
    let mut a = DMatrix::zeros(2 * n, 2 * n);
    let mut b = DMatrix::zeros(2 * n, n);
    let mut q = DMatrix::zeros(2 * n, 2 * n);
    for i in 0..n {
        a[(i, n + i)] = 1.0;
        a[(n + i, i)] = -k / m;
        a[(n + i, n + i)] = -c / m;
        b[(n + i, i)] = g / m;
        q[(i, i)] = 1.0 / (1e-3f64).powi(2);
        q[(n + i, n + i)] = 1.0 / (0.01f64).powi(2);
    }
    let r = DMatrix::identity(n, n) / (10e3f64).powi(2);
    (a, b, q, r)
}

#[test]
fn scalar_care_matches_closed_form() {
    for &(a, b, q, r) in &[
        (1.0, 2.0, 3.0, 4.0),
        (-5.0, 0.1, 1e3, 1e-4),
        (0.0, 1.0, 1.0, 1.0),
        (1e3, 1.0, 1e-6, 1.0),
    ] {
        let sol = care(&dmatrix![a], &dmatrix![b], &dmatrix![q], &dmatrix![r], None).unwrap();
        let exact = (a + (a * a + b * b * q / r).sqrt()) * r / (b * b);
        let err = (sol.x[(0, 0)] - exact).abs() / exact;
        assert!(
            err < 1e-13,
            "a={a} b={b} q={q} r={r}: {} vs {exact}",
            sol.x[(0, 0)]
        );
        assert!(sol.relative_residual < 1e-14);
    }
}

#[test]
fn random_care_is_accurate() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for n in [2, 3, 5, 8, 16] {
        for m in [1, 2, n] {
            let a = random(n, n, &mut rng) * 2.0;
            let b = random(n, m, &mut rng);
            let c = random(n, n, &mut rng);
            let q = &c * c.transpose();
            let r = DMatrix::identity(m, m);
            let sol = care(&a, &b, &q, &r, None).unwrap();
            let rel = care_residual(&a, &b, &q, &r, None, None, &sol.x).unwrap();
            assert!(rel <= sol.residual_floor, "n={n} m={m}: {rel:e}");
            assert!(closed_loop_margin(&a, &b, &sol.gain) < 0.0);
            assert_eq!(sol.x, sol.x.transpose());
        }
    }
}

#[test]
fn ring_of_five_matches_the_single_spa() {
    let (a1, b1, q1, r1) = ring(1);
    let one = care(&a1, &b1, &q1, &r1, None).unwrap();
    let (a, b, q, r) = ring(5);
    let sol = care(&a, &b, &q, &r, None).unwrap();
    assert!(sol.relative_residual < 1e-12, "{}", sol.relative_residual);
    for i in 0..5 {
        for (bi, bj) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            let got = sol.x[(bi * 5 + i, bj * 5 + i)];
            let want = one.x[(bi, bj)];
            assert!((got - want).abs() <= 1e-10 * want.abs(), "{got} vs {want}");
        }
    }
}

#[test]
fn cross_term_is_equivalent_to_a_shifted_problem() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (n, m) = (4, 2);
    let a = random(n, n, &mut rng);
    let b = random(n, m, &mut rng);
    let c = random(n, n, &mut rng);
    let s = random(n, m, &mut rng) * 0.1;
    let q = &c * c.transpose() + &s * s.transpose();
    let r = DMatrix::identity(m, m);
    let with = care(&a, &b, &q, &r, Some(&s)).unwrap();
    let at = &a - &b * s.transpose();
    let qt = &q - &s * s.transpose();
    let without = care(&at, &b, &qt, &r, None).unwrap();
    assert!((&with.x - &without.x).norm() < 1e-12 * with.x.norm());
    let k = b.transpose() * &with.x + s.transpose();
    assert!((&with.gain - k).norm() < 1e-12 * with.gain.norm());
}

#[test]
fn errors_are_typed() {
    let a = dmatrix![1.0, 0.0; 0.0, -1.0];
    let b = dmatrix![0.0; 1.0];
    let q = DMatrix::identity(2, 2);
    let r = dmatrix![1.0];
    assert!(matches!(
        care(&a, &b, &q, &r, None),
        Err(Error::NotStabilizable { .. })
    ));

    let rot = dmatrix![0.0, 1.0; -1.0, 0.0];
    let zero = DMatrix::zeros(2, 2);
    assert!(matches!(
        care(&rot, &b, &zero, &r, None),
        Err(Error::NotDetectable { .. })
    ));
    let small_b = dmatrix![0.0; 1e-3];
    let e = care(&rot, &small_b, &zero, &r, None).unwrap_err();
    assert!(matches!(e, Error::NotDetectable { .. }), "{e}");
    // The size of B does not decide controllability (R rescales it): a tiny B
    // still reaches the mode, which Q does not see.
    let tiny_b = dmatrix![0.0; 1e-12];
    let e = care(&rot, &tiny_b, &zero, &r, None).unwrap_err();
    assert!(matches!(e, Error::NotDetectable { .. }), "{e}");

    assert!(matches!(
        care(&a, &b, &q, &dmatrix![0.0], None),
        Err(Error::Singular { .. })
    ));
    // An indefinite Q is allowed; the unstable mode of A is still out of reach.
    assert!(matches!(
        care(&a, &b, &-&q, &r, None),
        Err(Error::NotStabilizable { .. })
    ));
    let mut nan = q.clone();
    nan[(1, 1)] = f64::NAN;
    assert!(matches!(
        care(&a, &b, &nan, &r, None),
        Err(Error::NotFinite { .. })
    ));
    assert!(matches!(
        care(&a, &dmatrix![1.0; 2.0; 3.0], &q, &r, None),
        Err(Error::DimensionMismatch { .. })
    ));
    let asym = dmatrix![1.0, 0.5; 0.0, 1.0];
    assert!(matches!(
        care(&a, &b, &asym, &r, None),
        Err(Error::NotSymmetric { .. })
    ));
}

/// Accuracy and time on the ring at the sizes of the benchmarks
/// (`cargo test -p rispa-core --release -- --ignored --nocapture ring_sizes`).
#[test]
#[ignore = "slow in debug builds; a measurement, run by hand"]
fn ring_sizes() {
    for spas in [5, 50, 250] {
        let (a, b, q, r) = ring(spas);
        let start = std::time::Instant::now();
        let sol = care(&a, &b, &q, &r, None).unwrap();
        let secs = start.elapsed().as_secs_f64();
        let max_re = sol
            .closed_loop_eigenvalues
            .iter()
            .map(|e| e.re)
            .fold(f64::NEG_INFINITY, f64::max);
        println!(
            "{} states: relative residual {:.2e}, spectral abscissa {max_re:.4}, {secs:.3} s",
            2 * spas,
            sol.relative_residual
        );
    }
}

#[test]
fn random_dare_is_accurate() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for n in [1, 2, 3, 6, 12] {
        for m in [1, 2] {
            let a = random(n, n, &mut rng) * 1.5;
            let b = random(n, m, &mut rng);
            let c = random(n, n, &mut rng);
            let q = &c * c.transpose();
            let r = DMatrix::identity(m, m);
            let sol = dare(&a, &b, &q, &r, None).unwrap();
            let rel = dare_residual(&a, &b, &q, &r, None, None, &sol.x).unwrap();
            assert!(rel <= sol.residual_floor, "n={n} m={m}: {rel:e}");
            let radius = crate::linalg::eigenvalues(&(&a - &b * &sol.gain))
                .unwrap()
                .iter()
                .map(|e| e.norm())
                .fold(0.0, f64::max);
            assert!(radius < 1.0, "n={n} m={m}: {radius}");
        }
    }
}

#[test]
fn dare_handles_singular_a_and_the_cross_term() {
    // A nilpotent: A is singular.
    let a = dmatrix![0.0, 1.0, 0.0; 0.0, 0.0, 1.0; 0.0, 0.0, 0.0];
    let b = dmatrix![0.0; 0.0; 1.0];
    let q = DMatrix::identity(3, 3);
    let r = dmatrix![1.0];
    let sol = dare(&a, &b, &q, &r, None).unwrap();
    assert!(sol.relative_residual < 1e-14);
    let s = dmatrix![0.1; 0.0; 0.2];
    let with = dare(&a, &b, &q, &r, Some(&s)).unwrap();
    let without = dare(
        &(&a - &b * s.transpose()),
        &b,
        &(&q - &s * s.transpose()),
        &r,
        None,
    )
    .unwrap();
    assert!((&with.x - &without.x).norm() < 1e-12 * with.x.norm());
}

#[test]
fn dare_errors_are_typed() {
    let a = dmatrix![1.5, 0.0; 0.0, 0.5];
    let b = dmatrix![0.0; 1.0];
    let q = DMatrix::identity(2, 2);
    let r = dmatrix![1.0];
    assert!(matches!(
        dare(&a, &b, &q, &r, None),
        Err(Error::NotStabilizable { .. })
    ));
    // A rotation on the unit circle that Q does not see.
    let (c, s) = (0.6, 0.8);
    let rot = dmatrix![c, -s; s, c];
    let e = dare(&rot, &b, &DMatrix::zeros(2, 2), &r, None).unwrap_err();
    assert!(matches!(e, Error::NotDetectable { .. }), "{e}");
}

/// Worst residuals over many random and badly scaled problems
/// (`cargo test -p rispa-core --release -- --ignored --nocapture stress`).
#[test]
#[ignore = "a measurement, run by hand"]
fn stress() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for &(n, trials) in &[(4usize, 400usize), (20, 100), (60, 20), (150, 3)] {
        let mut worst_c: f64 = 0.0;
        let mut worst_d: f64 = 0.0;
        let mut failures = Vec::new();
        for trial in 0..trials {
            let m = 1 + trial % 3;
            let scale = 10f64.powf(rng.random_range(-3.0..3.0));
            let a = random(n, n, &mut rng) * rng.random_range(0.1..3.0);
            let b = random(n, m, &mut rng);
            let c = random(n, n, &mut rng);
            let q = &c * c.transpose() * scale;
            let r = DMatrix::identity(m, m) / scale * 10f64.powf(rng.random_range(-3.0..3.0));
            match care(&a, &b, &q, &r, None) {
                Ok(s) => worst_c = worst_c.max(s.relative_residual),
                Err(e) => failures.push(format!("care n={n} trial={trial}: {e}")),
            }
            let ad = &a / (a.norm() / n as f64).max(1e-3) * 0.5;
            match dare(&ad, &b, &q, &r, None) {
                Ok(s) => worst_d = worst_d.max(s.relative_residual),
                Err(e) => failures.push(format!("dare n={n} trial={trial}: {e}")),
            }
        }
        println!(
            "n={n}: worst CARE {worst_c:.2e}, worst DARE {worst_d:.2e}, {} failures",
            failures.len()
        );
        for f in failures.iter().take(5) {
            println!("  {f}");
        }
    }
    // Lightly damped modes near the axis that Q barely sees.
    for damping in [1e-2, 1e-4, 1e-6, 1e-8] {
        let a = dmatrix![-damping, 1.0, 0.0; -1.0, -damping, 0.0; 0.0, 0.0, -1.0];
        let b = dmatrix![0.0; 1.0; 1.0];
        let q = DMatrix::from_diagonal(&nalgebra::dvector![1e-6, 0.0, 1.0]);
        let r = dmatrix![1.0];
        match care(&a, &b, &q, &r, None) {
            Ok(s) => println!(
                "damping {damping:e}: residual {:.2e}, abscissa {:.3e}",
                s.relative_residual,
                s.closed_loop_eigenvalues
                    .iter()
                    .map(|e| e.re)
                    .fold(f64::NEG_INFINITY, f64::max)
            ),
            Err(e) => println!("damping {damping:e}: {e}"),
        }
    }
}

/// Dense options with the CARE method named.
fn dense_with(method: CareMethod) -> RiccatiOptions {
    RiccatiOptions {
        method,
        exploit_structure: false,
        ..RiccatiOptions::default()
    }
}

#[test]
fn options_are_honoured_and_validated() {
    let (a, b, q, r) = ring(5);
    // Both dense methods, forced by name (the ring would otherwise be solved
    // block by block), reach the rounding floor and agree.
    let schur = care_with(&a, &b, &q, &r, None, &dense_with(CareMethod::Schur)).unwrap();
    let sign = care_with(&a, &b, &q, &r, None, &dense_with(CareMethod::SignFunction)).unwrap();
    for sol in [&schur, &sign] {
        let rel = care_residual(&a, &b, &q, &r, None, None, &sol.x).unwrap();
        assert!(rel <= sol.residual_floor, "{rel:e}");
        assert!(closed_loop_margin(&a, &b, &sol.gain) < 0.0);
    }
    assert!((&schur.x - &sign.x).norm() <= 1e-12 * schur.x.norm());
    // Without refinement the ordered Schur solution is accepted only above its
    // floor (floor_factor = ∞), and is close to the refined one.
    let direct = RiccatiOptions {
        max_refinement_steps: 0,
        floor_factor: f64::INFINITY,
        ..dense_with(CareMethod::Schur)
    };
    let unrefined = care_with(&a, &b, &q, &r, None, &direct).unwrap();
    assert!((&unrefined.x - &schur.x).norm() <= 1e-8 * schur.x.norm());
    let unbalanced = RiccatiOptions {
        balance: false,
        ..dense_with(CareMethod::Schur)
    };
    let sol2 = care_with(&a, &b, &q, &r, None, &unbalanced).unwrap();
    assert!((&schur.x - &sol2.x).norm() < 1e-11 * schur.x.norm());
    for bad in [0.0, -1.0, f64::NAN] {
        let o = RiccatiOptions {
            residual_tolerance: bad,
            ..RiccatiOptions::default()
        };
        assert!(matches!(
            care_with(&a, &b, &q, &r, None, &o),
            Err(Error::InvalidParameter { .. })
        ));
        assert!(matches!(
            dare_with(&a, &b, &q, &r, None, &o),
            Err(Error::InvalidParameter { .. })
        ));
    }
    for bad in [0.5, f64::NAN] {
        let o = RiccatiOptions {
            floor_factor: bad,
            ..RiccatiOptions::default()
        };
        let e = care_with(&a, &b, &q, &r, None, &o).unwrap_err();
        assert!(
            matches!(&e, Error::InvalidParameter { name, .. } if name == "floor_factor"),
            "{e}"
        );
    }
    // An impossible cap turns into a typed failure, not a wrong answer.
    let strict = RiccatiOptions {
        residual_tolerance: 1e-300,
        ..RiccatiOptions::default()
    };
    let e = care_with(&a, &b, &q, &r, None, &strict).unwrap_err();
    assert!(matches!(e, Error::ResidualTooLarge { .. }), "{e}");
}

#[test]
fn auto_falls_back_to_the_schur_method() {
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let n = 7;
    let a = random(n, n, &mut rng);
    let b = random(n, 2, &mut rng);
    let c = random(n, n, &mut rng);
    let (q, r) = (c.transpose() * c, DMatrix::identity(2, 2));
    let schur = care_with(&a, &b, &q, &r, None, &dense_with(CareMethod::Schur)).unwrap();
    test_hooks::FAIL_SIGN.set(true);
    let auto = care_with(&a, &b, &q, &r, None, &dense_with(CareMethod::Auto));
    let named = care_with(&a, &b, &q, &r, None, &dense_with(CareMethod::SignFunction));
    test_hooks::FAIL_SIGN.set(false);
    // Auto took the Schur path (the same X to the bit); the sign function by
    // name, failing, leaves it to Newton–Kleinman from a stabilizing gain (the
    // last fallback), which reaches the same X.
    assert_eq!(auto.unwrap().x, schur.x);
    let named = named.unwrap();
    assert!((&named.x - &schur.x).norm() <= 1e-12 * schur.x.norm());
    let rel = care_residual(&a, &b, &q, &r, None, None, &named.x).unwrap();
    assert!(rel <= named.residual_floor, "{rel:e}");
}

#[test]
fn dare_falls_back_to_hewer_from_a_stabilizing_gain() {
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let n = 6;
    let a = random(n, n, &mut rng) * 1.4;
    let b = random(n, 2, &mut rng);
    let c = random(n, n, &mut rng);
    let (q, r) = (c.transpose() * c, DMatrix::identity(2, 2));
    let dense = RiccatiOptions {
        exploit_structure: false,
        ..RiccatiOptions::default()
    };
    let direct = dare_with(&a, &b, &q, &r, None, &dense).unwrap();
    // The balanced and the unbalanced doubling both fail: Hewer's iteration
    // from the gain of a well-scaled auxiliary DARE takes over.
    test_hooks::FAIL_DOUBLING.set(2);
    let fallback = dare_with(&a, &b, &q, &r, None, &dense);
    let left = test_hooks::FAIL_DOUBLING.get();
    test_hooks::FAIL_DOUBLING.set(0);
    assert_eq!(left, 0, "both doublings ran");
    let fallback = fallback.unwrap();
    let rel = dare_residual(&a, &b, &q, &r, None, None, &fallback.x).unwrap();
    assert!(rel <= fallback.residual_floor, "{rel:e}");
    assert!((&fallback.x - &direct.x).norm() <= 1e-10 * direct.x.norm());
}

#[test]
fn newton_kleinman_goes_over_to_bartels_stewart_when_the_sign_lyapunov_stalls() {
    // CAREX #14 (Arnold/Laub 1984, Ex. 2): poorly separated closed-loop
    // spectrum, where the sign-function Lyapunov solves limit the Newton steps.
    let e = 1e-6;
    let a = dmatrix![-e, 1.0, 0.0, 0.0; -1.0, -e, 0.0, 0.0; 0.0, 0.0, e, 1.0; 0.0, 0.0, -1.0, e];
    let b = DMatrix::from_element(4, 1, 1.0);
    let q = DMatrix::from_element(4, 4, 1.0);
    let r = dmatrix![1.0];
    test_hooks::BARTELS_STEWART_RETRIES.set(0);
    let sol = care(&a, &b, &q, &r, None).unwrap();
    assert!(test_hooks::BARTELS_STEWART_RETRIES.get() > 0);
    let rel = care_residual(&a, &b, &q, &r, None, None, &sol.x).unwrap();
    assert!(rel <= sol.residual_floor, "{rel:e}");
    assert!(closed_loop_margin(&a, &b, &sol.gain) < 0.0);
}

#[test]
fn eigenvalues_of_repeated_blocks_converge() {
    // nalgebra's QR without exceptional shifts stalls on this kind of matrix.
    let (a, b, q, r) = ring(20);
    let sol = care(&a, &b, &q, &r, None).unwrap();
    let e = crate::linalg::eigenvalues(&(&a - &b * &sol.gain)).unwrap();
    assert_eq!(e.len(), 40);
    // The same spectrum (the structured solve lists it block by block).
    let mut left = sol.closed_loop_eigenvalues.clone();
    let scale = left.iter().map(|y| y.norm()).fold(0.0, f64::max);
    for x in &e {
        let (i, d) = left
            .iter()
            .enumerate()
            .map(|(i, y)| (i, (x - y).norm() / scale))
            .min_by(|p, q| p.1.total_cmp(&q.1))
            .unwrap();
        assert!(d <= 1e-12, "{x}: {d:e}");
        left.swap_remove(i);
    }
    let perm = dmatrix![0.0, 0.0, 1.0; 1.0, 0.0, 0.0; 0.0, 1.0, 0.0];
    let e = crate::linalg::eigenvalues(&perm).unwrap();
    for v in e {
        assert!((v.norm() - 1.0).abs() < 1e-14);
    }
}

/// Solves the problems that a comparison script wrote under `$RISPA_CMP_DIR`
/// (`a.txt`, `b.txt`, `q.txt`, `r.txt`, `kind.txt` per folder) and writes `x.txt`
/// or `err.txt` beside them.
#[test]
#[ignore = "driven by an external comparison script"]
fn solve_problem_files() {
    let Some(root) = std::env::var_os("RISPA_CMP_DIR") else {
        return;
    };
    let read = |path: std::path::PathBuf| -> DMatrix<f64> {
        let text = std::fs::read_to_string(path).unwrap();
        let rows: Vec<Vec<f64>> = text
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
            .collect();
        DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
    };
    let mut dirs: Vec<_> = std::fs::read_dir(root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    dirs.sort();
    for d in dirs {
        let (a, mut b, q, r) = (
            read(d.join("a.txt")),
            read(d.join("b.txt")),
            read(d.join("q.txt")),
            read(d.join("r.txt")),
        );
        if b.nrows() != a.nrows() {
            b = b.transpose();
        }
        let kind = std::fs::read_to_string(d.join("kind.txt")).unwrap();
        let result = if kind.trim() == "care" {
            care(&a, &b, &q, &r, None).map(|s| s.x)
        } else {
            dare(&a, &b, &q, &r, None).map(|s| s.x)
        };
        match result {
            Ok(x) => {
                let rows: Vec<String> = x
                    .row_iter()
                    .map(|row| {
                        row.iter()
                            .map(|v| format!("{v:.17e}"))
                            .collect::<Vec<_>>()
                            .join(" ")
                    })
                    .collect();
                std::fs::write(d.join("x.txt"), rows.join("\n")).unwrap();
            }
            Err(e) => std::fs::write(d.join("err.txt"), e.to_string()).unwrap(),
        }
    }
}

#[test]
fn cheap_control_is_solved_at_its_rounding_floor() {
    // Q·10⁸ and R·10⁻⁸: the Hamiltonian's small eigenvalues lose their ±λ pairing
    // even in LAPACK; the residual's rounding floor rises with the cancellation
    // in X B R⁻¹ Bᵀ X against Q, and the solve must reach it.
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for _ in 0..5 {
        let n = 6;
        let a = random(n, n, &mut rng) * 2.0;
        let b = random(n, 2, &mut rng);
        let c = random(n, n, &mut rng);
        let q = &c * c.transpose() * 1e8;
        let r = DMatrix::identity(2, 2) * 1e-8;
        let sol = care(&a, &b, &q, &r, None).unwrap();
        let rel = care_residual(&a, &b, &q, &r, None, None, &sol.x).unwrap();
        assert!(
            rel <= sol.residual_floor,
            "{rel:e} above {:e}",
            sol.residual_floor
        );
        assert!(closed_loop_margin(&a, &b, &sol.gain) < 0.0);
        // A cap below the residual refuses the same answer, with its numbers.
        let capped = RiccatiOptions {
            residual_tolerance: 0.5 * sol.relative_residual,
            ..RiccatiOptions::default()
        };
        let e = care_with(&a, &b, &q, &r, None, &capped).unwrap_err();
        assert!(
            matches!(e, Error::ResidualTooLarge { tolerance, .. } if tolerance == capped.residual_tolerance),
            "{e}"
        );
    }
}

/// Time and accuracy of each dense CARE method on the ring
/// (`cargo test -p rispa-core --release -- --ignored --nocapture method_timings`).
#[test]
#[ignore = "a measurement, run by hand"]
fn method_timings() {
    use std::time::Instant;
    for spas in [5usize, 10, 20, 50, 250] {
        let (a, b, q, r) = ring(spas);
        let reps = if spas <= 20 {
            200
        } else if spas <= 50 {
            10
        } else {
            1
        };
        for method in [CareMethod::Schur, CareMethod::SignFunction] {
            let o = RiccatiOptions {
                method,
                ..RiccatiOptions::default()
            };
            let t = Instant::now();
            let mut sol = care_with(&a, &b, &q, &r, None, &o).unwrap();
            for _ in 1..reps {
                sol = care_with(&a, &b, &q, &r, None, &o).unwrap();
            }
            let dt = t.elapsed().as_secs_f64() / reps as f64;
            println!(
                "{} states {method:?}: {dt:.3e} s, residual {:.2e}",
                2 * spas,
                sol.relative_residual
            );
        }
    }
}

#[test]
fn weight_definiteness_shortcuts_agree_with_the_whole_weight() {
    // The O(n²) paths (diagonal dominance; Q and R on their own without a
    // cross term) must decide as the Cholesky/eigenvalue test of the whole
    // [[Q, 0], [0, R]] does, including just inside and outside the tolerance.
    let mut rng = ChaCha8Rng::seed_from_u64(rand::random());
    for _ in 0..200 {
        let (n, m) = (rng.random_range(1..6), rng.random_range(1..4));
        let psd = |k: usize, rng: &mut ChaCha8Rng| {
            // Singular (rank k − 1), so that the shift below decides the sign
            // of the smallest eigenvalue.
            let f = random(k, k - 1, rng);
            let mut w = &f * f.transpose();
            if rng.random_bool(0.3) {
                w = DMatrix::from_diagonal(&w.diagonal());
                w[(k - 1, k - 1)] = 0.0;
            }
            // A negative eigenvalue just inside or outside the tolerance.
            let shift = 10f64.powf(rng.random_range(-14.0..-6.0)) * w.norm().max(1.0);
            if rng.random_bool(0.5) {
                w -= DMatrix::identity(k, k) * shift;
            }
            w
        };
        // Of different scales, so that a tolerance relative to the wrong
        // norm would decide differently.
        let scale = 10f64.powf(rng.random_range(-4.0..4.0));
        let (q, r) = (psd(n, &mut rng), psd(m, &mut rng) * scale);
        let zero = DMatrix::zeros(n, m);
        assert_eq!(
            checks::weight_is_psd(&q, &r, None),
            checks::weight_is_psd(&q, &r, Some(&zero)),
            "q = {q}, r = {r}"
        );
    }
    // Dominance is sufficient, not necessary: an indefinite matrix is caught.
    assert!(checks::weight_is_psd(
        &dmatrix![2.0, 1.0; 1.0, 2.0],
        &dmatrix![1.0],
        None
    ));
    assert!(!checks::weight_is_psd(
        &dmatrix![1.0, 2.0; 2.0, 1.0],
        &dmatrix![1.0],
        None
    ));
}
