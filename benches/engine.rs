//! Simulation engine speed: `generate` at 5, 1 000 and 10 000 SPAs, decoupled
//! and as a coupled ring, simulated exactly (zero-order hold) and, at 5 SPAs,
//! by RK4 for comparison; and the same run streamed into an in-memory MCAP file.
//!
//! `cargo bench --bench engine` (add a filter such as `-- simulate/decoupled`).

use std::hint::black_box;
use std::io::Cursor;
use std::ops::ControlFlow;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rispa_core::generate::{GenerateRequest, ParamsSource, RingSpec};
use rispa_core::params::{ParamOverrides, RingOverrides};
use rispa_core::scenario::Scenario;
use rispa_core::simulate::Integrator;
use rispa_mcap::Invocation;
use rispa_ops::{generate_trajectory, GenerateInputs};

/// The paper's 80 % step on a ring of `spas`, with neighbour spring `coupling_n_per_m` (N/m).
fn request(spas: usize, coupling_n_per_m: f64, integrator: Integrator) -> GenerateRequest {
    let mut request = GenerateRequest::new(Scenario::Symmetric { occlusion: 0.8 });
    request.ring = RingSpec {
        spas: Some(spas),
        params: ParamsSource::Overrides(ParamOverrides {
            ring: Some(RingOverrides {
                coupling_stiffness_n_per_m: Some(coupling_n_per_m),
                ..RingOverrides::default()
            }),
            ..ParamOverrides::default()
        }),
        seed: 0,
    };
    request.simulation.integrator = integrator;
    request
}

fn simulate(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulate");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(5));
    for (name, coupling) in [("decoupled", 0.0), ("coupled", 200.0)] {
        for spas in [5usize, 1_000, 10_000] {
            let request = request(spas, coupling, Integrator::Exact);
            group.bench_with_input(BenchmarkId::new(name, spas), &request, |bench, request| {
                bench.iter(|| {
                    let generation = request.prepare().expect("the ring is valid");
                    black_box(generation.simulate().expect("the run is stable"))
                })
            });
        }
    }
    let rk4 = request(5, 0.0, Integrator::Rk4);
    group.bench_function("rk4/5", |bench| {
        bench.iter(|| black_box(rk4.prepare().unwrap().simulate().unwrap()))
    });
    group.finish();
}

fn file(c: &mut Criterion) {
    let mut group = c.benchmark_group("file");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(5));
    let inputs = GenerateInputs {
        invocation: Invocation::library(),
        attachments: Vec::new(),
    };
    for spas in [5usize, 1_000] {
        let request = request(spas, 0.0, Integrator::Exact);
        group.bench_with_input(
            BenchmarkId::new("mcap", spas),
            &request,
            |bench, request| {
                bench.iter(|| {
                    let file = generate_trajectory(request, &inputs).unwrap();
                    black_box(file.write_to(Cursor::new(Vec::new()), "bench").unwrap())
                })
            },
        );
    }
    // Streaming to disk, as the CLI does.
    let dir = std::env::temp_dir().join(format!("rispa-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary directory");
    let request = request(1_000, 0.0, Integrator::Exact);
    group.bench_function("stream/1000", |bench| {
        bench.iter(|| {
            let path = dir.join("stream.mcap");
            let _ = std::fs::remove_file(&path);
            black_box(
                rispa_ops::generate_file(&request, &inputs, &path, &mut |_| {
                    ControlFlow::Continue(())
                })
                .unwrap(),
            )
        })
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, simulate, file);
criterion_main!(benches);
