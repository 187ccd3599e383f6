//! rispa against SciPy on committed reference problems: SciPy's own CARE and
//! DARE test cases (the CAREX/DAREX collections, complex, generalized and
//! infeasible cases) and rispa's own (the ring, badly scaled weights, modes
//! near the axis, random systems, their zero-order-hold DAREs). On each,
//! rispa's residual, recomputed here from X, is at least as good as SciPy's
//! (or within the rounding floor rispa reports); the closed loop, recomputed
//! here from the gain, is stable; X matches the exact solution where the
//! collection gives one and SciPy's where the problem is well conditioned.
//! Problems without a stabilizing solution raise the named error. The data
//! were made by `tests/data/riccati/make_reference.py` (see its docstring).

use nalgebra::Complex;
use nalgebra::DMatrix;

type Complex64 = Complex<f64>;
use rispa_core::linalg::eigenvalues;
use rispa_core::riccati::{
    care_complex, care_generalized, care_residual, dare_complex, dare_generalized, dare_residual,
    RiccatiOptions, RiccatiSolution,
};
use serde_json::Value;

/// A stored matrix: rows, `{"re", "im"}` rows, or `{"shape", "entries"}`.
fn complex_matrix(v: &Value) -> DMatrix<Complex64> {
    let rows = |v: &Value| -> Vec<Vec<f64>> {
        v.as_array()
            .expect("rows")
            .iter()
            .map(|r| {
                r.as_array()
                    .expect("row")
                    .iter()
                    .map(|x| x.as_f64().expect("number"))
                    .collect()
            })
            .collect()
    };
    if let Some(shape) = v.get("shape") {
        let (r, c) = (
            shape[0].as_u64().expect("rows") as usize,
            shape[1].as_u64().expect("cols") as usize,
        );
        let mut m = DMatrix::zeros(r, c);
        for e in v["entries"].as_array().expect("entries") {
            let (i, j) = (
                e[0].as_u64().unwrap() as usize,
                e[1].as_u64().unwrap() as usize,
            );
            m[(i, j)] = Complex64::new(e[2].as_f64().unwrap(), 0.0);
        }
        return m;
    }
    let (re, im) = match v.get("re") {
        Some(re) => (rows(re), Some(rows(&v["im"]))),
        None => (rows(v), None),
    };
    let cols = re.first().map_or(0, |r| r.len());
    DMatrix::from_fn(re.len(), cols, |i, j| {
        Complex64::new(re[i][j], im.as_ref().map_or(0.0, |im| im[i][j]))
    })
}

fn is_complex(v: &Value) -> bool {
    v.get("re").is_some()
}

fn real(m: &DMatrix<Complex64>) -> DMatrix<f64> {
    m.map(|v| v.re)
}

fn load(name: &str) -> Vec<Value> {
    let path = format!(
        "{}/../../tests/data/riccati/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).expect("reference file");
    let doc: Value = serde_json::from_str(&text).expect("reference JSON");
    doc["problems"].as_array().expect("problems").clone()
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Care,
    Dare,
}

/// One problem solved by rispa (complex data by the complex solver), with the
/// independently recomputed residual and closed-loop eigenvalues.
struct Outcome {
    x: DMatrix<Complex64>,
    residual: f64,
    /// Eigenvalues of E⁻¹(A − BK), recomputed from the returned gain.
    closed_loop: Vec<Complex64>,
}

fn solve(kind: Kind, p: &Value) -> Result<Outcome, rispa_core::Error> {
    let get = |k: &str| p.get(k).map(complex_matrix);
    let (a, b, q, r) = (
        get("a").unwrap(),
        get("b").unwrap(),
        get("q").unwrap(),
        get("r").unwrap(),
    );
    let (s, e) = (get("s"), get("e"));
    let options = RiccatiOptions::default();
    let complex = ["a", "b", "q", "r"].iter().any(|k| is_complex(&p[*k]));
    let closed = |a: &DMatrix<Complex64>, b: &DMatrix<Complex64>, k: &DMatrix<Complex64>| {
        let c = a - b * k;
        let c = match &e {
            Some(e) => e.clone().lu().solve(&c).expect("E invertible"),
            None => c,
        };
        // The eigenvalues of the complex closed loop are among those of its
        // real embedding (each with its conjugate).
        let embedded = DMatrix::from_fn(2 * c.nrows(), 2 * c.ncols(), |i, j| {
            let n = c.nrows();
            let v = c[(i % n, j % n)];
            match (i < n, j < n) {
                (true, true) | (false, false) => v.re,
                (true, false) => -v.im,
                (false, true) => v.im,
            }
        });
        eigenvalues(&embedded).expect("closed-loop eigenvalues")
    };
    if complex {
        let sol: RiccatiSolution<Complex64> = match kind {
            Kind::Care => care_complex(&a, &b, &q, &r, s.as_ref(), e.as_ref(), &options)?,
            Kind::Dare => dare_complex(&a, &b, &q, &r, s.as_ref(), e.as_ref(), &options)?,
        };
        let residual = match kind {
            Kind::Care => care_residual(&a, &b, &q, &r, s.as_ref(), e.as_ref(), &sol.x),
            Kind::Dare => dare_residual(&a, &b, &q, &r, s.as_ref(), e.as_ref(), &sol.x),
        }
        .expect("shapes");
        let closed_loop = closed(&a, &b, &sol.gain);
        return Ok(Outcome {
            x: sol.x,
            residual,
            closed_loop,
        });
    }
    let (ar, br, qr, rr) = (real(&a), real(&b), real(&q), real(&r));
    let (sr, er) = (s.as_ref().map(real), e.as_ref().map(real));
    let sol = match kind {
        Kind::Care => care_generalized(&ar, &br, &qr, &rr, sr.as_ref(), er.as_ref(), &options)?,
        Kind::Dare => dare_generalized(&ar, &br, &qr, &rr, sr.as_ref(), er.as_ref(), &options)?,
    };
    let residual = match kind {
        Kind::Care => care_residual(&ar, &br, &qr, &rr, sr.as_ref(), er.as_ref(), &sol.x),
        Kind::Dare => dare_residual(&ar, &br, &qr, &rr, sr.as_ref(), er.as_ref(), &sol.x),
    }
    .expect("shapes");
    let gain = sol.gain.map(|v| Complex64::new(v, 0.0));
    let closed_loop = closed(&a, &b, &gain);
    Ok(Outcome {
        x: sol.x.map(|v| Complex64::new(v, 0.0)),
        residual,
        closed_loop,
    })
}

/// rispa's residual must not exceed SciPy's, or be at the rounding level of
/// well-scaled data.
fn meets(rispa: f64, scipy: Option<f64>) -> bool {
    rispa <= scipy.unwrap_or(0.0).max(1e-14)
}

// NaN must fail the comparisons, hence `!(x <= bound)`.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn run(kind: Kind, file: &str) {
    let mut report = Vec::new();
    let mut failures = Vec::new();
    for p in load(file) {
        let name = p["name"].as_str().expect("name").to_string();
        let result = solve(kind, &p);
        if let Some(expected) = p["expect_error"].as_str() {
            match result {
                Err(e) if format!("{e:?}").starts_with(expected) => {
                    report.push(format!("{name}: refused as expected: {e}"));
                }
                Err(e) => failures.push(format!("{name}: expected {expected}, got {e}")),
                Ok(o) => failures.push(format!(
                    "{name}: expected {expected}, got a solution (residual {:e})",
                    o.residual
                )),
            }
            continue;
        }
        let scipy = p["scipy_residual"].as_f64();
        let o = match result {
            Ok(o) => o,
            Err(e) => {
                failures.push(format!("{name}: {e} (SciPy {scipy:?})"));
                continue;
            }
        };
        if !meets(o.residual, scipy) {
            failures.push(format!("{name}: rispa {:e}, SciPy {scipy:?}", o.residual));
        }
        let stable = match kind {
            Kind::Care => o.closed_loop.iter().all(|e| e.re < 0.0),
            Kind::Dare => o.closed_loop.iter().all(|e| e.norm() < 1.0),
        };
        if !stable {
            failures.push(format!("{name}: the recomputed closed loop is not stable"));
        }
        let shown = scipy.map_or("failed".to_string(), |v| format!("{v:.1e}"));
        let mut line = format!("{name}: rispa {:.1e}, SciPy {shown}", o.residual);
        if let Some(exact) = p.get("exact_x").map(complex_matrix) {
            let err = (&o.x - &exact).norm() / exact.norm();
            line += &format!(", vs exact {err:.1e}");
            let kappa = p["x_condition"].as_f64().unwrap_or(1e16);
            if !(err <= 10.0 * kappa * (o.residual + f64::EPSILON)) {
                failures.push(format!("{name}: error {err:e} against the exact X"));
            }
        }
        // X against SciPy's where the problem determines X to 1e-8 or better:
        // both errors are at most about κ times their residuals.
        if let (Some(kappa), Some(x_scipy)) = (
            p["x_condition"].as_f64(),
            p.get("scipy_x").map(complex_matrix),
        ) {
            if kappa * f64::EPSILON <= 1e-8 {
                let diff = (&o.x - &x_scipy).norm() / x_scipy.norm();
                let allowed = 10.0 * kappa * (o.residual + scipy.unwrap_or(0.0) + f64::EPSILON);
                line += &format!(", vs SciPy {diff:.1e} (κ {kappa:.0e})");
                if !(diff <= allowed) {
                    failures.push(format!(
                        "{name}: X differs from SciPy's by {diff:e} (allowed {allowed:e})"
                    ));
                }
            }
        }
        report.push(line);
    }
    println!("{}", report.join("\n"));
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn care_meets_scipy_on_the_reference_problems() {
    run(Kind::Care, "care_reference.json");
}

#[test]
fn dare_meets_scipy_on_the_reference_problems() {
    run(Kind::Dare, "dare_reference.json");
}
