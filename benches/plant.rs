//! Benchmarks of the plant and the EDMD fit: one 60 s plant step (both presets), and the
//! default fit (K = 10 000) split into data generation and regression, each on one thread.
//!
//! The machine is shared, so every figure is reported against `baseline`, a fixed
//! floating-point workload measured in the same run: compare ratios, not times.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use stlc::koopman::{self, Dictionary, PAPER_SAMPLES, Sampling};
use stlc::plant::Plant;

/// A fixed workload for ratios: 10^5 dependent square roots and divisions.
fn baseline() -> f64 {
    let mut x = 1.5_f64;
    for i in 0..100_000 {
        x = (x + f64::from(i)).sqrt() / 1.000_001;
    }
    x
}

fn one_thread() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap_or_else(|e| panic!("cannot build a one-thread pool: {e}"))
}

fn benches(c: &mut Criterion) {
    c.bench_function("baseline", |b| b.iter(|| black_box(baseline())));

    for name in ["reconstructed", "table-a"] {
        let plant = Plant::preset(name).unwrap_or_else(|e| panic!("{e}"));
        let x0 = [15.0; 6];
        c.bench_function(&format!("plant_step_60s/{name}"), |b| {
            b.iter(|| black_box(plant.step_signals(black_box(&x0), &[26.5], &[10.0], 60.0)))
        });
    }

    let plant = Plant::preset("reconstructed").unwrap_or_else(|e| panic!("{e}"));
    let sampling = Sampling::paper(PAPER_SAMPLES, 0);
    let pool = one_thread();
    let mut group = c.benchmark_group("fit_k10000_one_thread");
    group.sample_size(10);
    group.bench_function("data_generation", |b| {
        b.iter(|| pool.install(|| black_box(koopman::generate(&plant, &sampling))))
    });
    let data = koopman::generate(&plant, &sampling).unwrap_or_else(|e| panic!("{e}"));
    let dictionary = Dictionary::paper();
    group.bench_function("regression", |b| {
        b.iter(|| black_box(koopman::fit_edmd(&plant, &dictionary, &data, 60.0)))
    });
    group.finish();
}

criterion_group!(plant_benches, benches);
criterion_main!(plant_benches);
