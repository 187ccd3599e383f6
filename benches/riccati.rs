//! Riccati solver speed: dense CARE and DARE on the ring of identical
//! mass-spring-dampers and on random well-posed systems, and the structured
//! (block-diagonal, block-circulant) fast paths up to 10⁵ SPAs.
//!
//! `cargo bench --bench riccati` (add a filter such as `-- care/dense` to run
//! a part). Every input is seeded; the 500-state case takes a few seconds per
//! sample, so its sample count is small.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rispa_core::control::bryson_weights;
use rispa_core::model::RingModel;
use rispa_core::params::RingParams;
use rispa_core::riccati::{self, CareMethod, RiccatiOptions};
use std::hint::black_box;
use std::time::Duration;

/// (A, B, Q, R) of the paper's ring of `spas` identical SPAs, optionally with
/// neighbour coupling through the soft layer (N/m).
fn ring(spas: usize, coupling_n_per_m: f64) -> [DMatrix<f64>; 4] {
    let mut params = RingParams::paper(spas).expect("the paper's ring is valid");
    params.coupling_stiffness_n_per_m = coupling_n_per_m;
    let model = RingModel::new(params).expect("the paper's ring is valid");
    let (q, r) = bryson_weights(spas, &model.params().weights);
    let ss = model.state_space();
    [ss.a.clone(), ss.b.clone(), q, r]
}

/// A random stabilizable problem: A with entries in ±1 (scaled), B n×m,
/// Q = CᵀC + 0.1 I, R = DᵀD + 0.5 I, seeded.
fn random_problem(n: usize, m: usize, seed: u64) -> [DMatrix<f64>; 4] {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut draw =
        |rows: usize, cols: usize| DMatrix::from_fn(rows, cols, |_, _| rng.random_range(-1.0..1.0));
    let a = draw(n, n) * (2.0 / (n as f64).sqrt());
    let b = draw(n, m);
    let c = draw(n, n);
    let d = draw(m, m);
    let q = c.transpose() * c + DMatrix::identity(n, n) * 0.1;
    let r = d.transpose() * d + DMatrix::identity(m, m) * 0.5;
    [a, b, q, r]
}

fn dense() -> RiccatiOptions {
    RiccatiOptions {
        exploit_structure: false,
        ..RiccatiOptions::default()
    }
}

fn care_dense(c: &mut Criterion) {
    let mut group = c.benchmark_group("care/dense");
    for states in [10usize, 100, 500] {
        if states >= 500 {
            group.sample_size(10);
            group.measurement_time(Duration::from_secs(20));
        } else {
            group.sample_size(if states >= 100 { 20 } else { 100 });
        }
        let [a, b, q, r] = ring(states / 2, 0.0);
        for method in [
            CareMethod::Auto,
            CareMethod::Schur,
            CareMethod::SignFunction,
        ] {
            let options = RiccatiOptions { method, ..dense() };
            group.bench_function(
                BenchmarkId::new(format!("ring/{method:?}"), states),
                |bench| {
                    bench.iter(|| {
                        riccati::care_with(&a, &b, &q, &r, None, black_box(&options))
                            .expect("the ring is well posed")
                    })
                },
            );
        }
        if states <= 100 {
            let [a, b, q, r] = random_problem(states, states / 5, 42);
            group.bench_function(BenchmarkId::new("random", states), |bench| {
                bench.iter(|| {
                    riccati::care_with(&a, &b, &q, &r, None, black_box(&dense()))
                        .expect("seeded problem is well posed")
                })
            });
        }
    }
    group.finish();
}

fn dare_dense(c: &mut Criterion) {
    let mut group = c.benchmark_group("dare/dense");
    group.sample_size(20);
    for states in [10usize, 100] {
        let [a, b, q, r] = ring(states / 2, 0.0);
        // Exact zero-order hold at 1 kHz.
        let dt_secs = 1e-3;
        let ad = (&a * dt_secs).exp();
        let n = a.nrows();
        let bd = a
            .clone()
            .lu()
            .solve(&((&ad - DMatrix::identity(n, n)) * &b))
            .expect("the ring's A is invertible");
        let (qd, rd) = (&q * dt_secs, &r * dt_secs);
        group.bench_function(BenchmarkId::new("ring", states), |bench| {
            bench.iter(|| {
                riccati::dare_with(&ad, &bd, &qd, &rd, None, black_box(&dense()))
                    .expect("the ring is well posed")
            })
        });
        let [a, b, q, r] = random_problem(states, states / 5, 7);
        let a = &a * 0.9;
        group.bench_function(BenchmarkId::new("random", states), |bench| {
            bench.iter(|| {
                riccati::dare_with(&a, &b, &q, &r, None, black_box(&dense()))
                    .expect("seeded problem is well posed")
            })
        });
    }
    group.finish();
}

/// The generators of the paper's SPA ring with neighbour coupling (N/m).
fn ring_generators(count: usize, coupling_n_per_m: f64) -> riccati::BlockCirculantProblem {
    let [a, b, q, r] = ring(3, coupling_n_per_m);
    let g = |m: &DMatrix<f64>, rows: &[usize], cols: &[usize]| {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])])
    };
    let a1 = g(&a, &[0, 3], &[1, 4]);
    let mut a_gen = vec![(0, g(&a, &[0, 3], &[0, 3]))];
    if coupling_n_per_m > 0.0 {
        a_gen.push((1, a1.clone()));
        a_gen.push((count - 1, a1));
    }
    riccati::BlockCirculantProblem::new(
        count,
        a_gen,
        vec![(0, g(&b, &[0, 3], &[0]))],
        vec![(0, g(&q, &[0, 3], &[0, 3]))],
        vec![(0, g(&r, &[0], &[0]))],
        vec![],
    )
    .expect("the ring's generators are valid")
}

fn care_structured(c: &mut Criterion) {
    let mut group = c.benchmark_group("care/structured");
    group.sample_size(20);
    for spas in [5usize, 1_000, 100_000] {
        // 10⁵ SPAs are 2·10⁵ states: the solver takes the ring by its generators.
        let problem = ring_generators(spas, 50.0);
        group.bench_function(BenchmarkId::new("circulant/generators", spas), |bench| {
            bench.iter(|| {
                riccati::care_block_circulant(black_box(&problem), &RiccatiOptions::default())
                    .expect("the ring is well posed")
            })
        });
        if spas <= 1_000 {
            // From dense matrices: detection, then the structured solve.
            for (name, coupling) in [
                ("decoupled/dense-input", 0.0),
                ("coupled/dense-input", 50.0),
            ] {
                let [a, b, q, r] = ring(spas, coupling);
                group.bench_function(BenchmarkId::new(name, spas), |bench| {
                    bench.iter(|| {
                        riccati::care(black_box(&a), &b, &q, &r, None)
                            .expect("the ring is well posed")
                    })
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, care_dense, dare_dense, care_structured);
criterion_main!(benches);
