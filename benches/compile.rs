//! Compile time and model size of the MILP encoding (issue 4).
//!
//! - `warm_water/{boolean,robust}/N`: the paper's spec (`specs/warm_water.stl`, checked once
//!   outside the loop), lowered and encoded over free columns for samples `0 ..= N`,
//!   `N` in 10, 100, 1000. Goal: under 100 µs at `N = 10`.
//! - `parts/lower`, `parts/encode`: the two halves of `warm_water/boolean/10`.
//! - `baseline/N`: creating the same free columns alone, the least any encoder does; the
//!   ratios `warm_water / baseline` are what to compare across machines.
//! - `disjunction/W` and `nesting/D` at `N = 100`: growing formulas (a `W`-way choice of bands
//!   under `always`; `D` alternating `always`/`eventually` over one predicate).
//! - `mpc_step`: one receding-horizon re-encode with the dense predictor (16 lifted states,
//!   10 steps, history of 5 samples), the per-step cost of the MPC runner.
//!
//! Model sizes, with binaries per (predicate, sample) against the standard encoding (one
//! binary per predicate per sample), are printed once per case before the timings.
//!
//! `cargo bench --bench compile`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use stlc::check::{CheckOptions, check_source};
use stlc::hir::{self, Role};
use stlc::ir::{LowerOptions, lower};
use stlc::milp::{
    CompileOptions, Compiled, EncodeOptions, Encoding, FreeColumns, History, MilpModel, RobustGoal,
    VarKind, compile, encode,
};
use stlc::model::{LinearModel, Matrices, ModelSignals, Quantity};
use stlc::mpc::{DensePredictor, PredictorRow, SignalPlan, StepSource, add_input_columns};
use stlc::span::Source;

const HORIZONS: [u32; 3] = [10, 100, 1000];

fn parse(text: &str) -> hir::Spec {
    check_source(&Source::new("bench.stl", text), &CheckOptions::default())
        .spec
        .unwrap_or_else(|| panic!("bench spec does not check:\n{text}"))
}

fn warm_water() -> hir::Spec {
    parse(include_str!("../specs/warm_water.stl"))
}

fn options(horizon: u32, encoding: Encoding) -> CompileOptions {
    CompileOptions {
        horizon,
        end: None,
        encode: EncodeOptions {
            encoding,
            ..EncodeOptions::default()
        },
    }
}

fn report(label: &str, c: &Compiled) {
    let m = &c.model;
    let binaries = m
        .vars()
        .iter()
        .filter(|v| v.kind == VarKind::Binary)
        .count();
    let standard = c.encoded.predicate_samples;
    println!(
        "size {label}: {} columns ({binaries} binary), {} rows, {} nonzeros; \
         binaries per (predicate, sample) {:.3} (standard encoding: {standard} binaries, 1.000)",
        m.num_vars(),
        m.num_rows(),
        m.num_nonzeros(),
        binaries as f64 / standard.max(1) as f64,
    );
}

fn bench_warm_water(c: &mut Criterion) {
    let spec = warm_water();
    let mut group = c.benchmark_group("warm_water");
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(2));
    for (name, encoding) in [
        ("boolean", Encoding::Boolean),
        ("robust", Encoding::Robust(RobustGoal::Maximize)),
    ] {
        for n in HORIZONS {
            let opts = options(n, encoding);
            let compiled = compile(&spec, &opts).unwrap_or_else(|e| panic!("{e}"));
            report(&format!("warm_water/{name}/{n}"), &compiled);
            group.bench_with_input(BenchmarkId::new(name, n), &opts, |b, opts| {
                b.iter(|| compile(black_box(&spec), opts))
            });
        }
    }
    group.finish();

    {
        let program = lower(&spec, &LowerOptions { end: 10 }).unwrap_or_else(|e| panic!("{e}"));
        c.bench_function("parts/lower", |b| {
            b.iter(|| lower(black_box(&spec), &LowerOptions { end: 10 }))
        });
        c.bench_function("parts/encode", |b| {
            b.iter(|| {
                let mut model = MilpModel::new();
                let cols = FreeColumns::new(&mut model, black_box(&program), 0, 10, History::new());
                encode(&program, &cols, &mut model, &EncodeOptions::default())
            })
        });
    }
    let mut group = c.benchmark_group("baseline");
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(2));
    for n in HORIZONS {
        let program = lower(&spec, &LowerOptions { end: n }).unwrap_or_else(|e| panic!("{e}"));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            b.iter(|| {
                let mut model = MilpModel::new();
                let cols = FreeColumns::new(&mut model, black_box(&program), 0, n, History::new());
                (model, cols)
            })
        });
    }
    group.finish();
}

/// `always[0 s, end] (x in band 0 || ... || x in band W-1)`.
fn disjunction(width: usize) -> hir::Spec {
    let bands: Vec<String> = (0..width)
        .map(|j| format!("(x >= {} && x <= {})", 10 * j, 10 * j + 5))
        .collect();
    parse(&format!(
        "period 1 s;\noutput x in [0, {}];\nspec choice = always[0 s, end] ({});\n",
        10 * width,
        bands.join(" || ")
    ))
}

/// `always[0, 3] eventually[0, 3] always[0, 3] ... (x >= 5)`, `depth` operators.
fn nesting(depth: usize) -> hir::Spec {
    let mut f = "(x >= 5)".to_owned();
    for d in 0..depth {
        let op = if d % 2 == 0 { "eventually" } else { "always" };
        f = format!("{op}[0 s, 3 s] ({f})");
    }
    parse(&format!(
        "period 1 s;\noutput x in [0, 10];\nspec nested = {f};\n"
    ))
}

fn bench_growing(c: &mut Criterion) {
    let mut group = c.benchmark_group("disjunction");
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(2));
    for width in [2usize, 4, 8] {
        let spec = disjunction(width);
        let opts = options(100, Encoding::Boolean);
        let compiled = compile(&spec, &opts).unwrap_or_else(|e| panic!("{e}"));
        report(&format!("disjunction/{width}"), &compiled);
        group.bench_with_input(BenchmarkId::from_parameter(width), &opts, |b, opts| {
            b.iter(|| compile(black_box(&spec), opts))
        });
    }
    group.finish();
    let mut group = c.benchmark_group("nesting");
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(2));
    for depth in [1usize, 2, 4] {
        let spec = nesting(depth);
        let opts = options(100, Encoding::Boolean);
        let compiled = compile(&spec, &opts).unwrap_or_else(|e| panic!("{e}"));
        report(&format!("nesting/{depth}"), &compiled);
        group.bench_with_input(BenchmarkId::from_parameter(depth), &opts, |b, opts| {
            b.iter(|| compile(black_box(&spec), opts))
        });
    }
    group.finish();
}

fn bench_mpc_step(c: &mut Criterion) {
    const LIFTED: usize = 16;
    const STEPS: u32 = 10;
    let spec = warm_water();
    let program = lower(&spec, &LowerOptions { end: 20 }).unwrap_or_else(|e| panic!("{e}"));
    let id = |name: &str| {
        spec.signal_by_name(name)
            .unwrap_or_else(|| panic!("no signal `{name}`"))
    };
    let (u, y, w) = (id("u"), id("y"), id("w"));
    // A stable, deterministic lifted model: a contraction plus a weak coupling.
    let a = DMatrix::from_fn(LIFTED, LIFTED, |i, j| {
        if i == j {
            0.9
        } else {
            0.01 / (1.0 + (i as f64 - j as f64).abs())
        }
    });
    let q = |n: &str, k: usize| -> Vec<Quantity> {
        (0..k)
            .map(|i| Quantity::new(format!("{n}{i}"), ""))
            .collect()
    };
    let linear = LinearModel::new(
        60.0,
        ModelSignals {
            inputs: q("u", 1),
            states: q("z", LIFTED),
            outputs: q("y", 1),
            disturbances: q("w", 1),
        },
        Matrices {
            a,
            b: DMatrix::from_fn(LIFTED, 1, |i, _| 0.05 / (1.0 + i as f64)),
            e: DMatrix::from_element(LIFTED, 1, 0.01),
            f: DVector::zeros(LIFTED),
            c: DMatrix::from_fn(1, LIFTED, |_, j| if j == 4 { 1.0 } else { 0.0 }),
            d: DMatrix::zeros(1, 1),
            g: DVector::zeros(1),
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let row = PredictorRow {
        c: DVector::from_fn(LIFTED, |j, _| if j == 4 { 1.0 } else { 0.0 }),
        d: vec![0.0],
        g: 0.0,
    };
    let dense = DensePredictor::new(&linear, &[0], &[row], STEPS as usize);
    let z0 = DVector::from_element(LIFTED, 35.0);
    let forecast = vec![vec![10.0; STEPS as usize]];
    let role_ok = spec.signal(u).role == Role::Input;
    assert!(role_ok);
    let step = || -> (MilpModel, usize) {
        let mut model = MilpModel::new();
        let k = 5;
        let cols = add_input_columns(
            &mut model,
            "u",
            u,
            k,
            STEPS as usize,
            (0.0, 26.5),
            Default::default(),
        );
        let y_exprs = dense
            .expressions(&z0, std::slice::from_ref(&cols), &forecast)
            .remove(0);
        let mut plans = vec![None; program.signals.len()];
        plans[u.index()] = Some(SignalPlan::Decision {
            history: vec![22.0; 5],
            columns: cols,
        });
        plans[y.index()] = Some(SignalPlan::Predicted {
            history: vec![30.0; 6],
            current: None,
            predicted: y_exprs,
        });
        plans[w.index()] = Some(SignalPlan::Forecast {
            history: vec![10.0; 5],
            forecast: forecast[0].clone(),
        });
        let traj = StepSource { k, plans };
        let enc = encode(&program, &traj, &mut model, &EncodeOptions::default())
            .unwrap_or_else(|e| panic!("{e}"));
        (model, enc.predicate_samples)
    };
    let (model, _) = step();
    println!(
        "size mpc_step: {} columns, {} rows, {} nonzeros",
        model.num_vars(),
        model.num_rows(),
        model.num_nonzeros()
    );
    c.bench_function("mpc_step", |b| b.iter(step));
}

criterion_group!(benches, bench_warm_water, bench_growing, bench_mpc_step);
criterion_main!(benches);
