//! Monitor throughput on traces of 10^6 samples at h = 1 s (issue 3), against a baseline
//! measured in the same run: one streaming `min` over the same signal, the cheapest pass a
//! monitor could make. CSV parsing is measured separately.
//!
//! The online monitor (`monitor::Online`, one sample at a time) is measured on the same
//! signal, and the float parsers candidate for the trace reader (std, `fast-float2`,
//! `lexical-core`) on its cells.
//!
//! `cargo bench --bench monitor`; criterion prints samples/s ("elem/s") for each.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use stlc::check::{CheckOptions, check_source};
use stlc::hir::{FormulaId, Spec};
use stlc::monitor::{self, Decided, MonitorOptions, Online, Trace};
use stlc::span::Source;

const N: usize = 1_000_000;

fn signal() -> Vec<f64> {
    (0..N)
        .map(|k| {
            let t = k as f64;
            (t * 0.001).sin() + 0.6 * (t * 0.37).sin()
        })
        .collect()
}

/// Checks `spec phi = FORMULA;` over one unitless output `x` sampled every second.
fn check(formula: &str) -> (Spec, FormulaId) {
    let text = format!("period 1 s;\noutput x;\nspec phi = {formula};\n");
    let src = Source::new("bench.stl", text.as_str());
    let checked = check_source(&src, &CheckOptions::default());
    let spec = checked
        .spec
        .unwrap_or_else(|| panic!("{}", checked.diagnostics.render_plain(&src)));
    let f = spec.requirements.first().unwrap().formula;
    (spec, f)
}

fn specs() -> Vec<(&'static str, Spec, FormulaId)> {
    [
        ("always_10", "always[0 s, 10 s] (x >= 0)"),
        (
            "always_implies_eventually",
            "always[0 s, 1000 s] (x > 0.5 -> eventually[0 s, 100 s] (x < 0))",
        ),
        ("until_1000", "(x < 0.5) until[0 s, 1000 s] (x < 0)"),
    ]
    .into_iter()
    .map(|(name, formula)| {
        let (spec, f) = check(formula);
        (name, spec, f)
    })
    .collect()
}

fn bench(c: &mut Criterion) {
    let x = signal();
    // Every bench spec declares the one signal `x`: the first spec's id serves for all.
    let (_, csv_spec, _) = specs().remove(0);
    let x_id = csv_spec.signal_by_name("x").unwrap();
    let trace = Trace::new([(x_id, x.clone())]).unwrap();
    let mut g = c.benchmark_group("monitor");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(20);
    g.measurement_time(Duration::from_secs(4));
    g.warm_up_time(Duration::from_secs(1));

    // Baseline: one streaming min over the samples (memory bound, no allocation).
    g.bench_function("baseline_min_over_slice", |bench| {
        bench.iter(|| black_box(&x).iter().fold(f64::INFINITY, |a, &v| a.min(v)))
    });
    // Baseline 2: allocate and write one output vector (what any all-samples monitor pays
    // per operator).
    g.bench_function("baseline_map_to_vec", |bench| {
        bench.iter(|| black_box(&x).iter().map(|v| v - 0.5).collect::<Vec<f64>>())
    });
    for (name, spec, f) in specs() {
        g.bench_function(name, |bench| {
            bench.iter(|| monitor::robustness(black_box(&spec), f, black_box(&trace)).unwrap())
        });
    }
    g.finish();
    report_ratios(&x, &trace);

    // CSV parsing of the same signal, with a time column.
    let mut text = String::from("time,x\n");
    for (k, v) in x.iter().enumerate() {
        text.push_str(&format!("{k},{v}\n"));
    }
    let mut g = c.benchmark_group("csv");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(8));
    g.bench_function("read_csv_1e6_rows", |bench| {
        bench.iter(|| {
            monitor::read_csv_bytes(black_box(text.as_bytes()), "bench.csv", &csv_spec, &[x_id])
                .unwrap()
        })
    });
    g.finish();

    bench_online(c, &x);
    bench_float_parsers(c, &x);
}

/// The online monitor over the same 10^6 samples, pushed one at a time (robustness and
/// satisfaction both), then `finish`.
fn bench_online(c: &mut Criterion, x: &[f64]) {
    let mut g = c.benchmark_group("online");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(8));
    g.warm_up_time(Duration::from_secs(1));
    for (name, spec, _) in specs() {
        g.bench_function(name, |bench| {
            let mut decided: Vec<Decided> = Vec::with_capacity(8);
            bench.iter(|| {
                let mut online = Online::all(&spec, &MonitorOptions::default()).unwrap();
                let mut count = 0usize;
                for &v in black_box(x) {
                    decided.clear();
                    online.push_into(&[v], &mut decided).unwrap();
                    count += decided.len();
                }
                count + online.finish().unwrap().len()
            })
        });
    }
    g.finish();
}

/// Parsing the cells of the trace (shortest round-trip text of each sample, as `--full`
/// and most tools write them) with each candidate parser.
fn bench_float_parsers(c: &mut Criterion, x: &[f64]) {
    let text: Vec<u8> = x
        .iter()
        .map(|v| format!("{v}"))
        .collect::<Vec<_>>()
        .join(",")
        .into_bytes();
    let cells: Vec<&[u8]> = text.split(|&b| b == b',').collect();
    let mut g = c.benchmark_group("float_parse");
    g.throughput(Throughput::Elements(cells.len() as u64));
    g.sample_size(20);
    g.measurement_time(Duration::from_secs(4));
    g.bench_function("std_from_str", |bench| {
        bench.iter(|| {
            black_box(&cells)
                .iter()
                .map(|c| std::str::from_utf8(c).unwrap().parse::<f64>().unwrap())
                .sum::<f64>()
        })
    });
    g.bench_function("fast_float2", |bench| {
        bench.iter(|| {
            black_box(&cells)
                .iter()
                .map(|c| fast_float2::parse::<f64, _>(c).unwrap())
                .sum::<f64>()
        })
    });
    g.bench_function("lexical_core", |bench| {
        bench.iter(|| {
            black_box(&cells)
                .iter()
                .map(|c| lexical_core::parse::<f64>(c).unwrap())
                .sum::<f64>()
        })
    });
    g.finish();
}

/// Median wall time of `runs` calls, in seconds.
fn median_s(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[runs / 2]
}

/// Throughput of each formula as a ratio of the baseline's, measured back to back (the
/// machine is shared, so absolute figures move with the load; the ratios much less).
fn report_ratios(x: &[f64], trace: &Trace) {
    const RUNS: usize = 15;
    let base = median_s(RUNS, || {
        black_box(black_box(x).iter().fold(f64::INFINITY, |a, &v| a.min(v)));
    });
    println!(
        "ratios (median of {RUNS}): baseline_min_over_slice {:.3e} samples/s",
        N as f64 / base
    );
    for (name, spec, f) in specs() {
        let t = median_s(RUNS, || {
            black_box(monitor::robustness(&spec, f, trace).unwrap());
        });
        println!(
            "ratios: {name} {:.3e} samples/s = {:.3} x baseline",
            N as f64 / t,
            base / t
        );
    }
}

// Plots off: criterion's plotters backend needs fonts this machine does not have, and the
// numbers are what we report.
criterion_group!(benches, bench);
criterion_main!(benches);
