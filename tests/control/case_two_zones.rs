//! The two-zone case study (docs/case-two-zones.md) end to end through the library: the
//! shipped spec, linear model, LTI plant and outside-temperature series; 24 hours of an
//! open-ended controller in the simulated loop; the monitor on the plant trace.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use stlc::experiment::{ClosedLoopTrace, ExperimentError, run_closed_loop, verify};
use stlc::mpc::{CostSettings, SolverBackend, SolverSettings, StepStatus};
use stlc::plant::{DisturbanceSeries, Plant};
use stlc::{CheckOptions, LinearModel, Mpc, MpcSettings};

fn file(p: &str) -> String {
    format!("{}/{p}", env!("CARGO_MANIFEST_DIR"))
}

fn controller(backend: SolverBackend) -> Mpc {
    let spec = stlc::check_file(file("specs/two_zones.stl"), &CheckOptions::default()).unwrap();
    let model = LinearModel::load(file("models/two_zones.toml")).unwrap();
    let settings = MpcSettings {
        horizon: 12,
        cost: CostSettings::quadratic(
            &[("t1", 1.0, 21.0), ("t2", 1.0, 21.0)],
            &[("q1", 0.01), ("q2", 0.01)],
        ),
        solver: SolverSettings {
            backend,
            ..SolverSettings::default()
        },
        ..MpcSettings::default()
    };
    Mpc::new(&spec, &model, settings).unwrap()
}

/// `periods` periods of the closed loop from 16 and 17 degC, no observer.
fn run(mpc: &mut Mpc, plant: &Plant, weather: &DisturbanceSeries, periods: u32) -> ClosedLoopTrace {
    run_closed_loop(mpc, plant, &[16.0, 17.0], weather, periods, &mut ())
        .unwrap()
        .trace
}

/// The inputs the plant felt, one row per period.
fn applied(trace: &ClosedLoopTrace) -> Vec<&[f64]> {
    trace
        .steps
        .iter()
        .filter(|s| s.applied())
        .map(|s| s.u.as_slice())
        .collect()
}

fn plant_and_weather() -> (Plant, DisturbanceSeries) {
    let plant = Plant::load(&file("plants/two-zones.toml")).unwrap();
    let series =
        DisturbanceSeries::load(file("data/outside_24h.csv").as_ref(), &["t_out"]).unwrap();
    (plant, series)
}

#[test]
fn a_day_of_the_two_zone_building_satisfies_its_spec_on_the_plant() {
    let mut mpc = controller(SolverBackend::BranchAndBound);
    let (plant, weather) = plant_and_weather();
    let trace = run(&mut mpc, &plant, &weather, 144);
    assert_eq!(trace.applied_steps(), 144, "every sample planned");
    let (last, planned) = trace.steps.split_last().unwrap();
    assert!(planned.iter().all(|s| s.status == StepStatus::Optimal));
    assert_eq!(last.status, StepStatus::Planned);
    let verdicts = verify(mpc.spec(), &trace, true).unwrap();
    let names: Vec<&str> = verdicts.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(
        names,
        ["shared_source", "warm_up", "not_too_warm", "priority"]
    );
    for v in &verdicts {
        assert!(
            v.samples > 100,
            "{}: judged at {} samples",
            v.name,
            v.samples
        );
        // Every requirement exactly, `shared_source` too: the QP relaxations meet
        // `q1 + q2 <= 5 kW` only to their row tolerance, and the controller repairs the
        // applied inputs onto the row.
        assert!(v.satisfied && v.robustness >= 0.0, "{v:?}");
    }
    // The shared source is the binding constraint of the morning warm-up.
    let peak = applied(&trace)
        .iter()
        .map(|u| u[0] + u[1])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!((peak - 5.0).abs() < 1e-6, "peak total power {peak}");
    // And between samples, no zone overheats.
    for s in &trace.steps[..144] {
        let max = s.y_max_between.as_ref().unwrap();
        assert!(max.iter().all(|t| *t <= 24.0));
    }
}

/// DAQP's branch and bound (`backend = "daqp"`) through the day: every step optimal, the
/// same verdicts as the default backend, and at every step the same cost to the exact-cost
/// tolerance and the same inputs to 1e-4 kW.
#[test]
fn with_daqp_the_day_has_the_default_backends_verdicts_and_costs() {
    let (plant, weather) = plant_and_weather();
    let mut default = controller(SolverBackend::BranchAndBound);
    let mut daqp = controller(SolverBackend::Daqp);
    let a = run(&mut default, &plant, &weather, 144);
    let b = run(&mut daqp, &plant, &weather, 144);
    assert_eq!(a.steps.len(), b.steps.len());
    let tol = stlc::mpc::DEFAULT_EXACT_TOLERANCE;
    for (x, y) in a.steps.iter().zip(&b.steps) {
        assert_eq!(x.status, y.status, "step {}", x.step);
        if let (Some(jx), Some(jy)) = (x.objective, y.objective) {
            assert!(
                (jx - jy).abs() <= 2.0 * tol * jx.abs().max(1.0),
                "step {}: J {jx} (branch and bound) vs {jy} (daqp)",
                x.step
            );
        }
        for (ux, uy) in x.u.iter().zip(&y.u) {
            assert!(
                (ux - uy).abs() < 1e-4 || (ux.is_nan() && uy.is_nan()),
                "step {}: u {ux} vs {uy}",
                x.step
            );
        }
    }
    let va = verify(default.spec(), &a, true).unwrap();
    let vb = verify(daqp.spec(), &b, true).unwrap();
    for (x, y) in va.iter().zip(&vb) {
        assert_eq!(
            (&x.name, x.satisfied, x.samples),
            (&y.name, y.satisfied, y.samples)
        );
        assert!((x.robustness - y.robustness).abs() < 1e-6, "{x:?} vs {y:?}");
    }
}

#[test]
fn with_highs_the_shared_source_holds_exactly_during_the_warm_up() {
    let mut mpc = controller(SolverBackend::Highs);
    let (plant, weather) = plant_and_weather();
    let trace = run(&mut mpc, &plant, &weather, 6);
    let verdicts = verify(mpc.spec(), &trace, true).unwrap();
    let source = verdicts.iter().find(|v| v.name == "shared_source").unwrap();
    assert!(source.satisfied && source.samples == 7, "{source:?}");
    assert!(applied(&trace).iter().any(|u| u[0] + u[1] >= 5.0 - 1e-9));
}

#[test]
fn plan_follows_the_plant_signals_by_name() {
    // The plant lists its inputs in the other order: the loop matches them by name. (Only
    // the first sample compares: after it the two plants' physics differ.)
    let text = std::fs::read_to_string(file("plants/two-zones.toml")).unwrap();
    let swapped = text
        .replacen("name = \"q1\"", "name = \"tmp\"", 1)
        .replacen("name = \"q2\"", "name = \"q1\"", 1)
        .replacen("name = \"tmp\"", "name = \"q2\"", 1);
    let plant = Plant::from_toml_str(&swapped, "swapped.toml").unwrap();
    let (_, weather) = plant_and_weather();
    let mut a = controller(SolverBackend::BranchAndBound);
    let mut b = controller(SolverBackend::BranchAndBound);
    let (straight, _) = plant_and_weather();
    let t1 = run(&mut a, &straight, &weather, 1);
    let t2 = run(&mut b, &plant, &weather, 1);
    assert_eq!(t2.input_names, ["q2", "q1"]);
    let (applied1, applied2) = (applied(&t1), applied(&t2));
    assert_eq!(applied1.len(), 1);
    for (u1, u2) in applied1.iter().zip(&applied2) {
        assert_eq!(u1[0], u2[1]);
        assert_eq!(u1[1], u2[0]);
    }
}

#[test]
fn every_plant_input_is_a_controller_input_by_name() {
    let text = std::fs::read_to_string(file("plants/two-zones.toml")).unwrap();
    let (_, weather) = plant_and_weather();
    let run_on = |plant_text: &str| {
        let plant = Plant::from_toml_str(plant_text, "changed.toml").unwrap();
        let mut mpc = controller(SolverBackend::BranchAndBound);
        run_closed_loop(&mut mpc, &plant, &[16.0, 17.0], &weather, 1, &mut ()).unwrap_err()
    };
    // The plant calls q2 otherwise: the controller's q2 would drive nothing.
    match run_on(&text.replacen("name = \"q2\"", "name = \"q9\"", 1)) {
        ExperimentError::SignalMismatch { role, name, plant } => {
            assert_eq!((role, name.as_str()), ("input", "q2"));
            assert_eq!(plant, "`q1`, `q9`");
        }
        other => panic!("{other:?}"),
    }
    // A third plant input that no controller input drives would be held at an invented value.
    let third = text
        .replacen(
            "[[disturbance]]",
            "[[input]]\nname = \"q3\"\nunit = \"kW\"\n\n[[disturbance]]",
            1,
        )
        .replacen(
            "B = [[0.0008333333333333334, 0.0], [0.0, 0.0005555555555555556]]",
            "B = [[0.0008333333333333334, 0.0, 0.0], [0.0, 0.0005555555555555556, 0.0]]",
            1,
        );
    match run_on(&third) {
        ExperimentError::UndrivenInput { name, controller } => {
            assert_eq!(name, "q3");
            assert_eq!(controller, "`q1`, `q2`");
        }
        other => panic!("{other:?}"),
    }
}

/// The final sample of an open-ended run applies nothing: its input is NaN in the trace (the
/// last plan's next input is not constrained by `shared_source` at that sample), and the
/// monitor reads the last applied input there.
#[test]
fn an_open_ended_run_ends_with_a_measurement_and_no_planned_input() {
    let mut mpc = controller(SolverBackend::Highs);
    let (plant, weather) = plant_and_weather();
    let trace = run(&mut mpc, &plant, &weather, 3);
    let last = trace.steps.last().unwrap();
    assert_eq!(last.status, StepStatus::Planned);
    assert!(last.u.iter().all(|u| u.is_nan()), "{:?}", last.u);
    assert_eq!(last.y_min_between, None);
    let monitored = stlc::experiment::verify::monitor_trace(mpc.spec(), &trace).unwrap();
    let spec = mpc.spec();
    let q1 = stlc::hir::SignalId(
        u32::try_from(spec.signals.iter().position(|s| s.name == "q1").unwrap()).unwrap(),
    );
    let column = monitored.signal(q1).unwrap();
    assert_eq!(column[3], trace.steps[2].u[0]);
}

/// A step that takes longer than its time budget carries a typed warning in its decision and
/// in the trace. A budget of zero forces it: every `plan` takes some time. With the default
/// budget (the 600 s period) no step of the building is late.
#[test]
fn a_plan_slower_than_its_budget_is_warned_in_the_decision_and_the_trace() {
    let (plant, weather) = plant_and_weather();
    let mut mpc = controller(SolverBackend::BranchAndBound);
    let on_time = run(&mut mpc, &plant, &weather, 3);
    assert!(on_time.overrun_steps().is_empty());

    let mut strict = controller(SolverBackend::BranchAndBound);
    let settings = MpcSettings {
        step_time_budget_s: Some(0.0),
        ..strict.settings().clone()
    };
    strict = Mpc::new(strict.spec(), strict.model().clone(), settings).unwrap();
    let forecast = stlc::Measurement::constant(vec![16.0, 17.0], &[5.0], 12);
    let d = strict.plan(0, &forecast).unwrap();
    let late = d.overrun.expect("a zero budget is always overrun");
    assert_eq!(late.sample, 0);
    assert_eq!(late.budget_s, 0.0);
    assert!(late.elapsed_s > 0.0);
    assert!(late.to_string().starts_with("step 0 took "), "{late}");
    strict.reset();
    let trace = run(&mut strict, &plant, &weather, 3);
    assert_eq!(trace.overrun_steps(), vec![0, 1, 2]);
}
