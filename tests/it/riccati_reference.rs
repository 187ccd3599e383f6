//! rispa against SciPy on committed reference problems (CAREX examples, the
//! ring, badly scaled weights, modes near the axis, random systems, and their
//! zero-order-hold DAREs): on each, rispa's residual is at least as good as
//! SciPy's (or at rounding level), and X matches the exact solution where the
//! collection gives one. Infeasible problems raise the named error. The data
//! were made by `tests/data/riccati/make_reference.py` (see its docstring).

use nalgebra::DMatrix;
use rispa_core::riccati::{care, dare};
use serde_json::Value;

use crate::support::{care_residual, dare_residual};

fn matrix(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            r.as_array()
                .expect("row")
                .iter()
                .map(|x| x.as_f64().expect("number"))
                .collect()
        })
        .collect();
    let cols = rows.first().map_or(0, |r| r.len());
    DMatrix::from_fn(rows.len(), cols, |i, j| rows[i][j])
}

fn load(name: &str) -> Vec<Value> {
    let path = format!("{}/tests/data/riccati/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("reference file");
    let doc: Value = serde_json::from_str(&text).expect("reference JSON");
    doc["problems"].as_array().expect("problems").clone()
}

/// rispa's residual must not exceed SciPy's (with a factor 2 for rounding
/// noise), or be at rounding level.
fn meets(rispa: f64, scipy: Option<f64>) -> bool {
    rispa <= (2.0 * scipy.unwrap_or(0.0)).max(1e-13)
}

#[test]
fn care_meets_scipy_on_the_reference_problems() {
    let mut report = Vec::new();
    for p in load("care_reference.json") {
        let name = p["name"].as_str().expect("name");
        let (a, b, q, r) = (
            matrix(&p["a"]),
            matrix(&p["b"]),
            matrix(&p["q"]),
            matrix(&p["r"]),
        );
        let result = care(&a, &b, &q, &r, None);
        if let Some(expected) = p["expect_error"].as_str() {
            let e = result.expect_err(name);
            assert!(
                format!("{e:?}").starts_with(expected),
                "{name}: expected {expected}, got {e}"
            );
            continue;
        }
        let scipy = p["scipy_residual"].as_f64();
        let sol = result.unwrap_or_else(|e| panic!("{name}: {e}"));
        let rel = care_residual(&a, &b, &q, &r, None, &sol.x);
        assert!(meets(rel, scipy), "{name}: rispa {rel:e}, SciPy {scipy:?}");
        assert!(
            sol.closed_loop_eigenvalues.iter().all(|e| e.re < 0.0),
            "{name}"
        );
        if !p["exact_x"].is_null() {
            let exact = matrix(&p["exact_x"]);
            let err = (&sol.x - &exact).norm() / exact.norm();
            report.push(format!("{name}: error vs exact {err:.1e}"));
            // Loose: some of these are ill conditioned by design.
            assert!(
                err < 1e-6,
                "{name}: relative error {err:e} against the exact solution"
            );
        }
        report.push(format!("{name}: rispa {rel:.1e}, SciPy {scipy:?}"));
    }
    println!("{}", report.join("\n"));
}

#[test]
fn dare_meets_scipy_on_the_reference_problems() {
    for p in load("dare_reference.json") {
        let name = p["name"].as_str().expect("name");
        let (a, b, q, r) = (
            matrix(&p["a"]),
            matrix(&p["b"]),
            matrix(&p["q"]),
            matrix(&p["r"]),
        );
        let scipy = p["scipy_residual"].as_f64();
        let sol = dare(&a, &b, &q, &r, None).unwrap_or_else(|e| panic!("{name}: {e}"));
        let rel = dare_residual(&a, &b, &q, &r, None, &sol.x);
        assert!(meets(rel, scipy), "{name}: rispa {rel:e}, SciPy {scipy:?}");
        assert!(
            sol.closed_loop_eigenvalues.iter().all(|e| e.norm() < 1.0),
            "{name}"
        );
    }
}
