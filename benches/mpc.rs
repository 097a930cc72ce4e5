//! MPC benchmarks: one step (the first of the paper's loop: build + solve, no plant), the
//! paper's 20-step closed loop (policy soften), and the same setup with
//! policy stop (steps 0-4, ending at the infeasible step 4 with its explanation: the per-step
//! cost of the transient), for the exact and l1 costs, each by branch and bound over Clarabel
//! relaxations (the default) and by HiGHS MILPs (the exact cost by tangent cuts): the HiGHS
//! runs are the baseline of the same run. Koopman and linearized predictors.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use stlc::check::{CheckOptions, check_source};
use stlc::mpc::setup::{self, PredictorChoice};
use stlc::mpc::{CostKind, Experiment, ExperimentConfig, InfeasibilityPolicy, SolverBackend};
use stlc::span::Source;

fn experiment(
    choice: &PredictorChoice,
    (cost, backend): (CostKind, SolverBackend),
    policy: InfeasibilityPolicy,
) -> Experiment {
    let src = Source::new("warm_water.stl", include_str!("../specs/warm_water.stl"));
    let spec = check_source(&src, &CheckOptions::default()).spec.unwrap();
    let mut config = ExperimentConfig::default();
    config.mpc.cost = cost;
    config.mpc.policy = policy;
    config.solver.backend = backend;
    let plant = setup::load_plant(&config).unwrap();
    let (predictor, _) = setup::predictor_for(choice, &plant, &config, spec.period_s).unwrap();
    Experiment::new(spec, plant, predictor, config).unwrap()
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
                b.iter(|| stop.run(vec![15.0; 6]).unwrap())
            });
            let full = experiment(&choice, cost, InfeasibilityPolicy::Soften);
            g.bench_function(format!("first_step/{name}/{cname}"), |b| {
                b.iter(|| full.plan_first_step(vec![15.0; 6]).unwrap())
            });
            g.bench_function(format!("closed_loop/{name}/{cname}"), |b| {
                b.iter(|| full.run(vec![15.0; 6]).unwrap())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
