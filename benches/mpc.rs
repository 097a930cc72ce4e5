//! MPC benchmarks on the paper's setup: `plan` per sample (the 20 samples of the paper's loop
//! replayed from recorded measurements, plant excluded: criterion's time / 20 is the mean
//! per-step `plan`), one step (the first of the loop, build + solve), the 20-step closed loop
//! with the plant (policy soften), and the same setup with policy stop (steps 0-4, ending at
//! the infeasible step 4 with its explanation), for the exact and l1 costs, each by branch and
//! bound over Clarabel relaxations (the default) and by HiGHS MILPs (the exact cost by tangent
//! cuts): the HiGHS runs are the baseline of the same run. Koopman and linearized predictors.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use stlc::check::{CheckOptions, check_source};
use stlc::experiment::setup::{self, PredictorChoice};
use stlc::experiment::{
    CostKind, Experiment, ExperimentConfig, InfeasibilityPolicy, SolverBackend,
};
use stlc::span::Source;
use stlc::{Measurement, Mpc};

fn experiment(
    choice: &PredictorChoice,
    (cost, backend): (CostKind, SolverBackend),
    policy: InfeasibilityPolicy,
) -> Experiment {
    let src = Source::new("warm_water.stl", include_str!("../specs/warm_water.stl"));
    let spec = check_source(&src, &CheckOptions::default()).spec.unwrap();
    let mut config = ExperimentConfig::default();
    config.mpc.settings.cost.kind = cost;
    config.mpc.settings.policy = policy;
    config.solver.backend = backend;
    let plant = setup::load_plant(&config).unwrap();
    let (predictor, _) = setup::predictor_for(choice, &plant, &config, spec.period_s).unwrap();
    Experiment::new(&spec, plant, predictor, config).unwrap()
}

/// The measurements of the closed loop of `exp` from 15 degC, in order.
fn recorded(exp: &Experiment) -> Vec<Measurement> {
    let outcome = exp.run(&[15.0; 6]).unwrap();
    outcome
        .trace
        .steps
        .iter()
        .take(outcome.trace.steps.len().saturating_sub(1))
        .map(|s| exp.measurement(s.step as u32, &s.x).unwrap())
        .collect()
}

fn replay(mpc: &Mpc, measurements: &[Measurement]) {
    let mut mpc = mpc.clone();
    for (k, m) in (0u32..).zip(measurements) {
        let d = mpc.plan(k, m).unwrap();
        if d.inputs().is_none() {
            break;
        }
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("mpc");
    g.sample_size(10);
    for (name, choice) in [
        ("koopman", PredictorChoice::Configured),
        ("linear", PredictorChoice::Linearized),
    ] {
        for (cname, cost) in [
            (
                "exact/bnb",
                (CostKind::Exact, SolverBackend::BranchAndBound),
            ),
            ("exact/highs", (CostKind::Exact, SolverBackend::Highs)),
            ("l1/bnb", (CostKind::L1, SolverBackend::BranchAndBound)),
            ("l1/highs", (CostKind::L1, SolverBackend::Highs)),
        ] {
            let stop = experiment(&choice, cost, InfeasibilityPolicy::Stop);
            g.bench_function(format!("until_infeasible/{name}/{cname}"), |b| {
                b.iter(|| stop.run(&[15.0; 6]).unwrap())
            });
            let full = experiment(&choice, cost, InfeasibilityPolicy::Soften);
            let measurements = recorded(&full);
            g.bench_function(format!("plan_20_steps/{name}/{cname}"), |b| {
                b.iter(|| replay(full.controller(), &measurements))
            });
            g.bench_function(format!("first_step/{name}/{cname}"), |b| {
                b.iter(|| full.plan_first_step(&[15.0; 6]).unwrap())
            });
            g.bench_function(format!("closed_loop/{name}/{cname}"), |b| {
                b.iter(|| full.run(&[15.0; 6]).unwrap())
            });
        }
    }
    g.finish();
}

/// The two-zone case study (docs/case-two-zones.md): `plan` per sample over the first four
/// hours (24 samples: the warm-up, where the shared source binds, and the approach to 21 degC),
/// replayed from the measurements of the closed loop with the shipped plant and forecast;
/// criterion's time / 24 is the mean per-step `plan`.
fn bench_two_zones(c: &mut Criterion) {
    use stlc::experiment::run_closed_loop;
    use stlc::mpc::CostSettings;
    use stlc::plant::{DisturbanceSeries, Plant};
    let file = |p: &str| format!("{}/{p}", env!("CARGO_MANIFEST_DIR"));
    let spec = stlc::check_file(file("specs/two_zones.stl"), &CheckOptions::default()).unwrap();
    let model = stlc::LinearModel::load(file("models/two_zones.toml")).unwrap();
    let settings = stlc::MpcSettings {
        horizon: 12,
        cost: CostSettings::quadratic(
            &[("t1", 1.0, 21.0), ("t2", 1.0, 21.0)],
            &[("q1", 0.01), ("q2", 0.01)],
        ),
        ..stlc::MpcSettings::default()
    };
    let fresh = Mpc::new(&spec, &model, settings).unwrap();
    let plant = Plant::load(&file("plants/two-zones.toml")).unwrap();
    let weather =
        DisturbanceSeries::load(file("data/outside_24h.csv").as_ref(), &["t_out"]).unwrap();
    let samples = 24;
    let trace = run_closed_loop(
        &mut fresh.clone(),
        &plant,
        &[16.0, 17.0],
        &weather,
        samples,
        &mut (),
    )
    .unwrap()
    .trace;
    let measurements: Vec<Measurement> = (0..samples as usize)
        .map(|k| Measurement {
            state: trace.steps[k].x.clone(),
            forecast: vec![
                weather
                    .samples(k, 12, spec.period_s)
                    .unwrap()
                    .iter()
                    .map(|w| w[0])
                    .collect(),
            ],
        })
        .collect();
    let mut g = c.benchmark_group("mpc");
    g.sample_size(10);
    g.bench_function("plan_24_steps/two_zones/exact/bnb", |b| {
        b.iter(|| replay(&fresh, &measurements))
    });
    g.finish();
}

/// The warm start (`SolverSettings::warm_start`: each step's branch and bound seeded with the
/// previous plan's binaries) against the cold start, same run: the paper's 20 samples replayed
/// from the same recorded measurements, K-MPC and L-MPC, exact cost by branch and bound. The
/// replay applies each decision's own input, so the two runs see the same measurements.
fn bench_warm_start(c: &mut Criterion) {
    let mut g = c.benchmark_group("mpc_warm_start");
    g.sample_size(20);
    for (name, choice) in [
        ("koopman", PredictorChoice::Configured),
        ("linear", PredictorChoice::Linearized),
    ] {
        let cold = experiment(
            &choice,
            (CostKind::Exact, SolverBackend::BranchAndBound),
            InfeasibilityPolicy::Soften,
        );
        let measurements = recorded(&cold);
        let mut warm = cold.controller().clone();
        let mut settings = warm.settings().clone();
        settings.solver.warm_start = true;
        warm = Mpc::new(warm.spec(), warm.model().clone(), settings).unwrap();
        g.bench_function(format!("plan_20_steps/{name}/cold"), |b| {
            b.iter(|| replay(cold.controller(), &measurements))
        });
        g.bench_function(format!("plan_20_steps/{name}/warm"), |b| {
            b.iter(|| replay(&warm, &measurements))
        });
    }
    g.finish();
}

criterion_group!(benches, bench_two_zones, bench, bench_warm_start);
criterion_main!(benches);
