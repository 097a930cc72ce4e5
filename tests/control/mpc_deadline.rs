//! A step's deadline on the paper's setup: the loop runs to the end under a budget smaller
//! than what step 0 needs, every applied input meets phi2, the trace and the summary say
//! which fallback was applied; a returned incumbent or shifted plan always meets the hard
//! constraints (input ranges, every requirement on inputs alone).
//!
//! The deadline of these tests is a relaxation budget ([`Deadline::Relaxations`]), which is the
//! same on every machine; the wall-clock deadline is tested only for "every step still has an
//! input" and for the limit a deadline that has already passed reports.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::panic)]

use std::cell::Cell;
use std::sync::OnceLock;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use stlc::check::CheckOptions;
use stlc::experiment::config::{Deadline, PredictorSettings};
use stlc::experiment::summary::summarize;
use stlc::experiment::{Experiment, ExperimentConfig, StepStatus, Termination, setup};
use stlc::hir::{Role, Spec};
use stlc::koopman::Predictor;
use stlc::milp::SolveStatus;
use stlc::monitor::{self, Trace};
use stlc::{Decision, Measurement, Mpc};

fn warm_water() -> &'static Spec {
    static S: OnceLock<Spec> = OnceLock::new();
    S.get_or_init(|| {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl");
        stlc::check_file(path, &CheckOptions::default()).unwrap()
    })
}

/// The paper's setup with K = 2000 EDMD samples (as `mpc.rs`, to keep the suite fast).
fn config(deadline: Option<Deadline>) -> ExperimentConfig {
    let mut c = ExperimentConfig {
        predictor: PredictorSettings {
            samples: 2000,
            ..PredictorSettings::default()
        },
        ..ExperimentConfig::default()
    };
    c.mpc.settings.deadline = deadline;
    c
}

fn koopman() -> &'static Predictor {
    static P: OnceLock<Predictor> = OnceLock::new();
    P.get_or_init(|| {
        let c = config(None);
        setup::fit_default_koopman(&setup::load_plant(&c).unwrap(), &c).unwrap()
    })
}

fn experiment(deadline: Option<Deadline>) -> Experiment {
    let c = config(deadline);
    let plant = setup::load_plant(&c).unwrap();
    Experiment::new(warm_water(), plant, koopman().clone(), c).unwrap()
}

/// Satisfaction of requirement `name` at every sample of a trace of the input alone.
fn input_requirement_holds(spec: &Spec, name: &str, u: &[f64]) -> bool {
    let u_id = spec.signal_by_name("u").unwrap();
    let req = spec.requirements.iter().find(|r| r.name == name).unwrap();
    let trace = Trace::new([(u_id, u.to_vec())]).unwrap();
    monitor::satisfaction(spec, req.formula, &trace).unwrap()[0]
}

/// Branch and bound needs more than one relaxation at step 0 of the paper's setup, so a budget
/// of one is a deadline below what step 0 takes; the loop still runs to the end, phi2 holds
/// at every applied input, and the trace and the summary name the fallbacks.
#[test]
fn a_budget_below_step_zero_still_runs_the_paper_loop_to_the_end() {
    let x0 = vec![15.0; 6];
    let unlimited = experiment(None).plan_first_step(&x0).unwrap();
    assert_eq!(unlimited.status, StepStatus::Optimal);
    assert!(unlimited.stats.solves > 1, "{:?}", unlimited.stats);

    let exp = experiment(Some(Deadline::Relaxations(1)));
    let outcome = exp.run(&x0).unwrap();
    assert_eq!(outcome.termination, Termination::HorizonReached);
    let steps = &outcome.trace.steps;
    assert_eq!(steps.len(), exp.end_sample() as usize + 1);
    let applied: Vec<f64> = steps.iter().map(|s| s.u[0]).collect();
    assert!(applied.iter().all(|u| u.is_finite()), "{applied:?}");
    assert!(input_requirement_holds(exp.spec(), "phi2", &applied));
    let kinds: Vec<StepStatus> = steps.iter().map(|s| s.status).collect();
    assert!(kinds.contains(&StepStatus::SafeInput), "{kinds:?}");
    assert!(kinds.contains(&StepStatus::ShiftedPlan), "{kinds:?}");
    // Step 0 has no previous plan: with no incumbent it can only be the safe input.
    assert!(matches!(
        kinds[0],
        StepStatus::SafeInput | StepStatus::Incumbent { .. } | StepStatus::Optimal
    ));

    let summary = summarize(&exp, &outcome, "warm_water.stl", "koopman").unwrap();
    let from_trace: Vec<usize> = steps
        .iter()
        .filter(|s| s.status.is_fallback())
        .map(|s| s.step)
        .collect();
    let from_summary: Vec<usize> = summary.fallback_steps.iter().map(|f| f.step).collect();
    assert_eq!(from_summary, from_trace);
    assert!(
        summary
            .plant_verdicts
            .iter()
            .any(|v| v.name == "phi2" && v.satisfied)
    );
    let text = stlc::experiment::report::render_summary(&summary, "K-MPC");
    assert!(text.contains("deadline fallbacks: "), "{text}");
    assert!(text.contains("safe_input at [0"), "{text}");
}

/// Without a deadline nothing is a fallback, and the summary says nothing about them.
#[test]
fn no_deadline_no_fallbacks() {
    let exp = experiment(None);
    let outcome = exp.run(&[15.0; 6]).unwrap();
    assert!(outcome.trace.steps.iter().all(|s| !s.status.is_fallback()));
    let summary = summarize(&exp, &outcome, "warm_water.stl", "koopman").unwrap();
    assert!(summary.fallback_steps.is_empty());
    let json = serde_json::to_string(&summary).unwrap();
    assert!(!json.contains("fallback_steps"), "{json}");
}

/// A wall-clock deadline further off than the clock can count (1e300 s, past what a
/// `Duration` holds) never comes: the loop runs as without a deadline, with no panic.
#[test]
fn a_deadline_beyond_the_clock_is_one_that_never_comes() {
    let far = experiment(Some(Deadline::Seconds(1e300)));
    let outcome = far.run(&[15.0; 6]).unwrap();
    let none = experiment(None).run(&[15.0; 6]).unwrap();
    assert_eq!(outcome.termination, Termination::HorizonReached);
    assert!(outcome.trace.steps.iter().all(|s| !s.status.is_fallback()));
    assert_eq!(outcome.trace.input(0), none.trace.input(0));
}

/// The wall-clock deadline (1 ms): whatever this machine manages, every step has an input
/// and the loop reaches the end.
#[test]
fn a_wall_clock_deadline_still_produces_an_input_at_every_step() {
    let exp = experiment(Some(Deadline::Seconds(0.001)));
    let outcome = exp.run(&[15.0; 6]).unwrap();
    assert_eq!(outcome.termination, Termination::HorizonReached);
    let applied: Vec<f64> = outcome.trace.input(0);
    assert!(applied.iter().all(|u| u.is_finite()), "{applied:?}");
    assert!(input_requirement_holds(exp.spec(), "phi2", &applied));
}

/// A deadline names the limit that stopped the step: a wall-clock deadline that has passed
/// before the first relaxation (1 ns after the step began, spent building its model) is a
/// time limit, a budget of no relaxations an iteration limit; both fall back. Step 0 has no
/// previous plan, so neither has an incumbent to return.
#[test]
fn a_deadline_names_the_limit_that_stopped_the_step() {
    let x0 = vec![15.0; 6];
    let clock = experiment(Some(Deadline::Seconds(1e-9)))
        .plan_first_step(&x0)
        .unwrap();
    assert_eq!(clock.limit, Some(SolveStatus::TimeLimit), "{clock:?}");
    assert!(clock.status.is_fallback(), "{:?}", clock.status);
    let budget = experiment(Some(Deadline::Relaxations(0)))
        .plan_first_step(&x0)
        .unwrap();
    assert_eq!(
        budget.limit,
        Some(SolveStatus::IterationLimit),
        "{budget:?}"
    );
    assert!(budget.status.is_fallback(), "{:?}", budget.status);
}

/// The hard constraints of a decision: every planned input inside its bounds, and every
/// requirement that reads only inputs holds on the applied history followed by the plan.
fn meets_hard_constraints(spec: &Spec, history: &[f64], d: &Decision) -> Result<(), String> {
    let plan = &d.planned_inputs[0];
    if plan.iter().any(|u| !(0.0..=26.5).contains(u)) {
        return Err(format!("input out of range: {plan:?}"));
    }
    let mut u = history.to_vec();
    u.extend_from_slice(plan);
    let u_id = spec.signal_by_name("u").unwrap();
    let trace = Trace::new([(u_id, u.clone())]).unwrap();
    for r in &spec.requirements {
        let reads = monitor::signals_used(spec, &[r.formula]);
        if reads.iter().all(|&s| spec.signal(s).role == Role::Input)
            && !monitor::satisfaction(spec, r.formula, &trace).unwrap()[0]
        {
            return Err(format!("`{}` fails on {u:?}", r.name));
        }
    }
    Ok(())
}

/// Property: under any relaxation budget and from any initial temperature, every incumbent
/// and every shifted plan (and the safe input) the controller returns meets the input ranges
/// and every input requirement of the spec on the history plus the plan.
#[test]
fn fallbacks_meet_the_hard_constraints() {
    let seen = Cell::new((0usize, 0usize));
    let spec = warm_water();
    let settings = |budget| {
        let mut s = config(Some(Deadline::Relaxations(budget))).mpc_settings(spec);
        s.deadline = Some(Deadline::Relaxations(budget));
        s
    };
    let plant = setup::load_plant(&config(None)).unwrap();
    let mut runner = TestRunner::new(Config {
        cases: 24,
        ..Config::default()
    });
    runner
        .run(
            &(0usize..6, 10.0f64..45.0, 0.0f64..1.0),
            |(budget, t0, spread)| {
                let mut mpc = Mpc::new(spec, koopman().clone(), settings(budget)).unwrap();
                let mut x: Vec<f64> = (0..6).map(|i| t0 + spread * i as f64).collect();
                let mut history = Vec::new();
                for k in 0..8u32 {
                    let d = mpc
                        .plan(k, &Measurement::constant(x.clone(), &[10.0], 10))
                        .unwrap();
                    if d.status.is_fallback() || d.status == StepStatus::Optimal {
                        meets_hard_constraints(spec, &history, &d)
                            .map_err(|e| TestCaseError::fail(format!("step {k}: {e}")))?;
                    }
                    let (inc, shifted) = seen.get();
                    match d.status {
                        StepStatus::Incumbent { .. } => seen.set((inc + 1, shifted)),
                        StepStatus::ShiftedPlan => seen.set((inc, shifted + 1)),
                        _ => {}
                    }
                    let Some(u) = d.inputs() else { break };
                    history.push(u[0]);
                    x = plant.step_signals(&x, &[u[0]], &[10.0], 60.0).unwrap().x;
                }
                Ok(())
            },
        )
        .unwrap();
    let (incumbents, shifted) = seen.get();
    assert!(
        incumbents > 0 && shifted > 0,
        "{incumbents} incumbents, {shifted} shifted plans"
    );
}

/// The warm start (the previous plan's binaries as branch and bound's first incumbent) finds
/// the same optimum at every step of the paper's loop: the same statuses, the same cost to
/// the exact cost's tolerance. (Tied optima may differ in the last digits of the inputs, so
/// the two runs' states, and the softened steps' violations, differ by solver tolerances.)
#[test]
fn warm_start_finds_the_same_optimum() {
    let cold = experiment(None);
    let mut c = config(None);
    c.solver.warm_start = true;
    let warm = Experiment::new(
        warm_water(),
        setup::load_plant(&c).unwrap(),
        koopman().clone(),
        c,
    )
    .unwrap();
    let a = cold.run(&[15.0; 6]).unwrap().trace.steps;
    let b = warm.run(&[15.0; 6]).unwrap().trace.steps;
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.status.label(), y.status.label(), "step {}", x.step);
        if let (StepStatus::Softened { violation: vx }, StepStatus::Softened { violation: vy }) =
            (x.status, y.status)
        {
            assert!((vx - vy).abs() <= 1e-6, "step {}: {vx} vs {vy}", x.step);
        }
        if let (Some(jx), Some(jy)) = (x.objective, y.objective) {
            assert!(
                (jx - jy).abs() <= 2e-6 * jx.abs().max(1.0),
                "step {}: {jx} vs {jy}",
                x.step
            );
        }
    }
}

/// The deadline in a config file: either form, and a non-positive time is refused.
#[test]
fn deadline_in_the_config_file() {
    let c = ExperimentConfig::from_toml("[mpc]\ndeadline = { relaxations = 2 }\n").unwrap();
    assert_eq!(c.mpc.settings.deadline, Some(Deadline::Relaxations(2)));
    let c = ExperimentConfig::from_toml("[mpc]\ndeadline = { seconds = 0.05 }\n").unwrap();
    assert_eq!(c.mpc.settings.deadline, Some(Deadline::Seconds(0.05)));
    assert!(ExperimentConfig::from_toml("[mpc]\ndeadline = { seconds = 0.0 }\n").is_err());
    assert!(ExperimentConfig::from_toml("[mpc]\ndeadline = { minutes = 1 }\n").is_err());
}
