//! The start heuristic of the robustness objective (`--start smooth`, the default): the start
//! is a solution of the MILP whose trajectory the monitor confirms, it leaves the optimum as
//! it is, and a search that finds nothing leaves the solve as it would be without it.

use stlc::hir::SignalId;
use stlc::hir::Spec;
use stlc::milp::VarKind;
use stlc::monitor::{self, Trace};
use stlc::mpc::StepStatus;
use stlc::solve::{self, Problem, SolveSettings, StartMethod};

use crate::support::{double_integrator, scenario_spec};

/// A row or bound may be off by HiGHS's primal feasibility tolerance (1e-7) times the
/// largest big-M of these scenarios (about 20).
const FEASIBILITY_TOL: f64 = 1e-5;

fn compiled(name: &str, x0: &[f64], horizon: usize, start: StartMethod) -> (Spec, Problem) {
    let spec = scenario_spec(name, horizon);
    let settings = SolveSettings {
        horizon,
        start,
        ..SolveSettings::default()
    };
    let problem = solve::compile(&spec, double_integrator(), x0, &settings).unwrap();
    (spec, problem)
}

#[test]
fn start_solves_the_milp_and_the_monitor_confirms_it() {
    let x0 = [1.0, 2.0, 0.0, 0.0];
    let horizon = 20;
    let (spec, problem) = compiled("reach_avoid", &x0, horizon, StartMethod::Smooth);
    let start = solve::find_start(&problem, StartMethod::Smooth).unwrap();
    // ReachAvoid's optimum (the goal's half width) is `rho`'s bound: the start attains it.
    assert!((start.rho - 0.5).abs() < 1e-6, "start rho {}", start.rho);

    // A solution of the MILP: bounds, integrality, every row.
    let model = problem.open_loop().model();
    let x = &start.values;
    assert_eq!(x.len(), model.num_vars());
    for (v, &value) in model.vars().iter().zip(x) {
        assert!(
            v.lo - FEASIBILITY_TOL <= value && value <= v.hi + FEASIBILITY_TOL,
            "{} = {value} outside [{}, {}]",
            v.name,
            v.lo,
            v.hi
        );
        if v.kind != VarKind::Continuous {
            assert_eq!(value, value.round(), "{} is not integral", v.name);
        }
    }
    for r in model.rows() {
        let a = r.expr.eval(x).unwrap();
        assert!(
            r.lo - FEASIBILITY_TOL <= a && a <= r.hi + FEASIBILITY_TOL,
            "row {}: {a} outside [{}, {}]",
            r.name,
            r.lo,
            r.hi
        );
    }

    // Its trajectory, read from the columns, satisfies the spec for the monitor with the
    // robustness the MILP claims.
    // The double integrator's inputs in model order; its states are columns per sample.
    let input_columns = problem.open_loop().input_columns();
    let signals = spec.signals.iter().enumerate().map(|(i, s)| {
        let id = SignalId(i as u32);
        let values: Vec<f64> = match ["ax", "ay"].iter().position(|n| *n == s.name) {
            // u_0 ..= u_T: the plan decides the input at the last sample too.
            Some(input) => input_columns[input].iter().map(|c| x[c.index()]).collect(),
            None => {
                let state = ["px", "py", "vx", "vy"]
                    .iter()
                    .position(|n| *n == s.name)
                    .unwrap();
                let later =
                    (1..=horizon as u32).map(|k| x[model.signal_var(id, k).unwrap().index()]);
                std::iter::once(x0[state]).chain(later).collect()
            }
        };
        (id, values)
    });
    let trace = Trace::with_len(horizon + 1, signals).unwrap();
    let verdicts = monitor::evaluate(&spec, &trace).unwrap();
    assert!(verdicts.iter().all(|v| v.satisfied), "{verdicts:?}");
    let robustness = verdicts
        .iter()
        .map(|v| v.robustness)
        .fold(f64::INFINITY, f64::min);
    assert!(
        robustness >= start.rho - solve::RHO_AGREEMENT_TOL,
        "monitor {robustness}, start rho {}",
        start.rho
    );
}

#[test]
fn start_leaves_the_optimum_as_it_is() {
    let cases: [(&str, &[f64], usize); 4] = [
        ("reach_avoid", &[1.0, 2.0, 0.0, 0.0], 10),
        ("narrow_passage", &[3.0, 3.6, 0.0, 0.0], 12),
        ("either_or", &[2.0, 2.0, 0.0, 0.0], 15),
        ("stepping_stones", &[2.0, 1.3, 0.0, 0.0], 10),
    ];
    for (name, x0, horizon) in cases {
        let solved = |start| {
            let (_, problem) = compiled(name, x0, horizon, start);
            solve::solve_problem(problem).unwrap()
        };
        let with = solved(StartMethod::Smooth);
        let without = solved(StartMethod::None);
        assert!(
            without.start.is_none(),
            "{name}: no heuristic without --start"
        );
        let report = with.start.as_ref().expect("the heuristic ran");
        assert_eq!(with.status, StepStatus::Optimal, "{name}");
        assert!(with.verified() && with.disagreement().is_none(), "{name}");
        let (a, b) = (with.rho.unwrap(), without.rho.unwrap());
        assert!(
            (a - b).abs() < 1e-6,
            "{name}: rho {a} with the start, {b} without"
        );
        if let Ok(found) = &report.outcome {
            let start_rho = found.rho;
            assert!(start_rho <= a + 1e-6, "{name}: a start above the optimum");
        }
    }
}

#[test]
fn a_start_that_finds_nothing_changes_nothing() {
    // Three steps cannot reach the goal: the heuristic finds no start, the solve proves
    // infeasibility as it does without it.
    let (_, problem) = compiled("reach_avoid", &[1.0, 2.0, 0.0, 0.0], 3, StartMethod::Smooth);
    let s = solve::solve_problem(problem).unwrap();
    assert_eq!(s.status, StepStatus::Infeasible);
    let report = s.start.expect("the heuristic ran");
    assert!(report.outcome.is_err(), "{report:?}");
}
