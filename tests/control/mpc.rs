//! The closed loop through the library API: the paper's setup (stop and soften), an
//! infeasible first step, the binding diagnostic, config files.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::panic)]

use std::sync::OnceLock;

use stlc::check::{CheckOptions, check_source};
use stlc::experiment::config::PredictorSettings;
use stlc::experiment::setup;
use stlc::experiment::summary::summarize;
use stlc::experiment::verify::verify;
use stlc::experiment::{
    Experiment, ExperimentConfig, ExperimentError, InfeasibilityPolicy, SolverBackend, StepRecord,
    StepStatus, Termination,
};
use stlc::hir::Spec;
use stlc::koopman::Predictor;
use stlc::mpc::MpcError;
use stlc::plant::Plant;
use stlc::span::Source;

const WARM_WATER: &str = include_str!("../../specs/warm_water.stl");

fn spec_with(text: &str, params: &[(&str, f64)]) -> Spec {
    let src = Source::new("warm_water.stl", text);
    let opts = CheckOptions {
        params: params.iter().map(|(n, v)| ((*n).to_owned(), *v)).collect(),
        ..CheckOptions::default()
    };
    let checked = check_source(&src, &opts);
    checked
        .spec
        .unwrap_or_else(|| panic!("{}", checked.diagnostics.render_plain(&src)))
}

/// The paper's setup with a smaller EDMD data set (K = 2000 instead of 10 000) so that the
/// debug-build suite stays fast; `STLC_LONG=1` runs the full K in `paper_setup_full_k`.
fn config() -> ExperimentConfig {
    ExperimentConfig {
        predictor: PredictorSettings {
            samples: 2000,
            ..PredictorSettings::default()
        },
        ..ExperimentConfig::default()
    }
}

fn plant() -> Plant {
    setup::load_plant(&config()).unwrap()
}

fn koopman() -> &'static Predictor {
    static P: OnceLock<Predictor> = OnceLock::new();
    P.get_or_init(|| setup::fit_default_koopman(&plant(), &config()).unwrap())
}

fn linear() -> &'static Predictor {
    static P: OnceLock<Predictor> = OnceLock::new();
    P.get_or_init(|| setup::fit_linearized(&plant(), &config(), 60.0).unwrap())
}

fn run_paper(predictor: &Predictor, config: ExperimentConfig) {
    let spec = spec_with(WARM_WATER, &[]);
    // Stop: the optimum waits at low power and plans y = 40 degC exactly at 420 s; the plant
    // heats more slowly than predicted, and at 240 s even full power is predicted to miss by
    // a fraction of a millikelvin. The run stops there and says so.
    let stop = ExperimentConfig {
        mpc: stlc::experiment::config::MpcTable {
            settings: stlc::MpcSettings {
                policy: InfeasibilityPolicy::Stop,
                ..config.mpc.settings.clone()
            },
            ..config.mpc.clone()
        },
        ..config.clone()
    };
    let exp = Experiment::new(&spec, plant(), predictor, stop).unwrap();
    let outcome = exp.run(&[15.0; 6]).unwrap();
    match &outcome.termination {
        Termination::Infeasible { step, explanation } => {
            assert!(*step >= 1 && *step <= 6, "step {step}");
            assert_eq!(explanation.requirements, vec!["phi1".to_owned()]);
            assert_eq!(explanation.sample, Some(7));
            let v = explanation.violation.unwrap();
            assert!(v > 0.0 && v < 0.05, "violation {v}");
        }
        other => panic!("expected an infeasible step, got {other:?}"),
    }
    assert_eq!(outcome.trace.steps[0].status, StepStatus::Optimal);

    // Soften: the run goes on, and the plant satisfies both specs (per the monitor).
    let soft = ExperimentConfig {
        mpc: stlc::experiment::config::MpcTable {
            settings: stlc::MpcSettings {
                policy: InfeasibilityPolicy::Soften,
                ..config.mpc.settings.clone()
            },
            ..config.mpc.clone()
        },
        ..config
    };
    let exp = Experiment::new(&spec, plant(), predictor, soft).unwrap();
    let outcome = exp.run(&[15.0; 6]).unwrap();
    assert_eq!(outcome.termination, Termination::HorizonReached);
    assert_eq!(outcome.trace.steps.len(), 21);
    let verdicts = verify(exp.spec(), &outcome.trace, false).unwrap();
    for v in &verdicts {
        assert!(
            v.satisfied,
            "{} violated on the plant: {}",
            v.name, v.robustness
        );
    }
    let summary = summarize(&exp, &outcome, "warm_water.stl", "koopman").unwrap();
    assert!(summary.all_satisfied(), "{summary:?}");
    assert!(summary.y_min_constrained.unwrap() >= 40.0);
    // Between samples the plant may dip below the sampled minimum; the summary reports it.
    assert!(summary.y_min_between.unwrap() <= summary.y_min_constrained.unwrap());
}

#[test]
fn paper_setup_stops_then_soften_satisfies_on_the_plant() {
    run_paper(koopman(), config());
}

#[test]
#[ignore = "slow (fits the paper's K = 10000 predictor): cargo test --release --test control -- --ignored paper_setup_full_k"]
fn paper_setup_full_k() {
    let config = ExperimentConfig::default();
    let p = setup::fit_default_koopman(&plant(), &config).unwrap();
    run_paper(&p, config);
}

/// The three backends (branch and bound over the crate's QP relaxations; HiGHS MILPs with
/// tangent cuts; DAQP's branch and bound) are independent implementations of the same
/// optimum: on the paper's setup they must apply the same inputs and reach the same J at
/// every step, to the exact-cost tolerance.
#[test]
fn branch_and_bound_and_highs_agree_on_the_closed_loop() {
    let spec = spec_with(WARM_WATER, &[]);
    let run = |backend: SolverBackend| {
        let mut config = config();
        config.solver.backend = backend;
        let exp = Experiment::new(&spec, plant(), koopman(), config).unwrap();
        exp.run(&[15.0; 6]).unwrap()
    };
    let bnb = run(SolverBackend::BranchAndBound);
    for other in [SolverBackend::Highs, SolverBackend::Daqp] {
        let oa = run(other);
        agree(&bnb, &oa, other);
    }
}

/// Two runs of the paper's loop agree step by step (see the test above).
fn agree(
    bnb: &stlc::experiment::MpcOutcome,
    oa: &stlc::experiment::MpcOutcome,
    other: SolverBackend,
) {
    assert_eq!(bnb.termination, oa.termination, "{other:?}");
    assert_eq!(bnb.trace.steps.len(), oa.trace.steps.len());
    let tol = ExperimentConfig::default()
        .mpc
        .settings
        .cost
        .exact_tolerance
        .0;
    for (a, b) in bnb.trace.steps.iter().zip(&oa.trace.steps) {
        assert_eq!(
            std::mem::discriminant(&a.status),
            std::mem::discriminant(&b.status),
            "step {}",
            a.step
        );
        if let (Some(ja), Some(jb)) = (a.objective, b.objective) {
            assert!(
                (ja - jb).abs() <= 4.0 * tol * ja.abs().max(1.0),
                "step {}: J {ja} (branch and bound) vs {jb} ({other:?})",
                a.step
            );
        }
        // Near-ties in J may pick slightly different inputs; 1e-3 kW is far below what
        // separates the modes (0.01 kW vs 21.2 kW).
        assert!(
            (a.u[0] - b.u[0]).abs() < 1e-3 || (a.u[0].is_nan() && b.u[0].is_nan()),
            "step {}: u {} vs {} ({other:?})",
            a.step,
            a.u[0],
            b.u[0]
        );
    }
}

/// `plan_first_step` is the first step of `run`: same input, same solver effort.
#[test]
fn the_first_planned_step_is_the_first_step_of_the_run() {
    let spec = spec_with(WARM_WATER, &[]);
    let exp = Experiment::new(&spec, plant(), koopman(), config()).unwrap();
    let planned = exp.plan_first_step(&[15.0; 6]).unwrap();
    let first = &exp.run(&[15.0; 6]).unwrap().trace.steps[0];
    assert_eq!(planned.status, first.status);
    assert_eq!(planned.inputs(), Some(first.u.clone()));
    assert_eq!(
        (
            planned.stats.rows,
            planned.stats.binaries,
            planned.stats.solves
        ),
        (first.rows, first.binaries, first.solves)
    );
}

#[test]
fn infeasible_first_step_names_the_spec_and_sample() {
    // From 5 degC the tank cannot reach 40 degC by 240 s even at full power.
    let spec = spec_with(WARM_WATER, &[("t_start", 240.0)]);
    let mut config = config();
    config.mpc.settings.policy = InfeasibilityPolicy::Stop;
    config.plant.x0 = Some(stlc::experiment::config::InitialState::Uniform(5.0));
    let exp = Experiment::new(&spec, plant(), linear(), config).unwrap();
    let outcome = exp.run(&[5.0; 6]).unwrap();
    let Termination::Infeasible { step, explanation } = &outcome.termination else {
        panic!("{:?}", outcome.termination);
    };
    assert_eq!(*step, 0);
    assert_eq!(explanation.requirements, vec!["phi1".to_owned()]);
    assert_eq!(explanation.sample, Some(4));
    assert!(explanation.violation.unwrap() > 1.0);
    let text = explanation.describe(60.0);
    assert!(
        text.contains("phi1 cannot be met at sample 4 (t = 240 s)"),
        "{text}"
    );
    assert_eq!(outcome.trace.steps.len(), 1);
    assert_eq!(outcome.trace.steps[0].status, StepStatus::Infeasible);
}

#[test]
fn margin_tightens_the_plan() {
    // The first plan with a margin keeps the predicted output above 40 + margin.
    let spec = spec_with(WARM_WATER, &[]);
    let mut config = config();
    config.mpc.settings.margin = 0.5;
    config.mpc.settings.policy = InfeasibilityPolicy::Soften;
    let exp = Experiment::new(&spec, plant(), linear(), config).unwrap();
    let with = exp.run(&[30.0; 6]).unwrap();
    let exp0 = Experiment::new(&spec, plant(), linear(), {
        let mut c = self::config();
        c.mpc.settings.policy = InfeasibilityPolicy::Soften;
        c
    })
    .unwrap();
    let without = exp0.run(&[30.0; 6]).unwrap();
    let min_after = |o: &stlc::experiment::MpcOutcome| {
        o.trace.steps[7..]
            .iter()
            .map(|s| s.y[0])
            .fold(f64::INFINITY, f64::min)
    };
    assert!(
        min_after(&with) > min_after(&without) + 0.2,
        "margin: {} vs {}",
        min_after(&with),
        min_after(&without)
    );
    assert!(with.trace.energy_hours(0) > without.trace.energy_hours(0));
}

#[test]
fn margin_growth_lets_the_paper_setup_run_to_the_end_under_stop() {
    // Without growth the paper's setup stops at an infeasible step (the plan rides y = 40 at
    // 420 s and the plant heats a few mK slower than predicted). With the tightening growing
    // by 5 mK per prediction step, each re-solve finds 5 mK of slack on the same absolute
    // sample, more than the predictor's one-step error: no step is infeasible.
    let spec = spec_with(WARM_WATER, &[]);
    let stop = |growth: f64| {
        let mut c = config();
        c.mpc.settings.policy = InfeasibilityPolicy::Stop;
        c.mpc.settings.margin_growth = growth;
        c
    };
    let exp = Experiment::new(&spec, plant(), koopman(), stop(0.0)).unwrap();
    let without = exp.run(&[15.0; 6]).unwrap();
    assert!(
        matches!(without.termination, Termination::Infeasible { .. }),
        "{:?}",
        without.termination
    );

    let growth = 0.005;
    let exp = Experiment::new(&spec, plant(), koopman(), stop(growth)).unwrap();
    let with = exp.run(&[15.0; 6]).unwrap();
    assert_eq!(with.termination, Termination::HorizonReached);
    assert_eq!(with.trace.steps.len(), 21);
    assert!(
        with.trace
            .steps
            .iter()
            .all(|s| s.status != StepStatus::Infeasible)
    );
    let verdicts = verify(exp.spec(), &with.trace, false).unwrap();
    for v in &verdicts {
        assert!(v.satisfied, "{} violated: {}", v.name, v.robustness);
    }
    // The one-step-ahead tightening is what the plant keeps at steady state: phi1's
    // robustness is at least the first step's growth.
    let phi1 = verdicts.iter().find(|v| v.name == "phi1").unwrap();
    assert!(
        phi1.robustness >= growth,
        "phi1 robustness {}",
        phi1.robustness
    );

    let mut bad = config();
    bad.mpc.settings.margin_growth = -0.01;
    let err = bad.validate().unwrap_err();
    assert!(err.to_string().contains("`mpc.margin_growth`"), "{err}");
}

#[test]
fn binding_mismatch_is_a_diagnostic_at_the_declaration() {
    let text = WARM_WATER.replace("output y : degC", "output temp : degC");
    let text = text.replace("(y >= 40 degC)", "(temp >= 40 degC)");
    let spec = spec_with(&text, &[]);
    let err = Experiment::new(&spec, plant(), linear(), config()).unwrap_err();
    let ExperimentError::Mpc(MpcError::Binding { name, at, .. }) = &err else {
        panic!("{err:?}");
    };
    assert_eq!(name, "temp");
    let decl = &text[at.start as usize..at.end as usize];
    assert!(decl.contains("temp"), "span covers `{decl}`");
    assert_eq!(
        miette::Diagnostic::code(&err).unwrap().to_string(),
        "stlc::mpc::binding"
    );

    let text = WARM_WATER.replace("input u : kW", "input u : W");
    let text = text.replace("0.001 kW", "1 W").replace("0.01 kW", "10 W");
    let text = text
        .replace("21.2 kW", "21200 W")
        .replace("26.5 kW", "26500 W");
    let text = text.replace("in [0, 26.5]", "in [0, 26500]");
    let spec = spec_with(&text, &[]);
    let err = Experiment::new(&spec, plant(), linear(), config()).unwrap_err();
    assert!(
        err.to_string()
            .contains("is in `W` but the model's input is in `kW`"),
        "{err}"
    );
}

#[test]
fn config_files() {
    let paper = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/paper.toml"))
        .unwrap();
    // The file spells out the paper's cost; the default leaves it to the paper's experiment:
    // the same controller settings.
    let from_file = ExperimentConfig::from_toml(&paper).unwrap();
    let default = ExperimentConfig::default();
    let spec = spec_with(
        &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl"))
            .unwrap(),
        &[],
    );
    assert_eq!(from_file.mpc_settings(&spec), default.mpc_settings(&spec));
    assert_eq!(
        (&from_file.predictor, &from_file.solver),
        (&default.predictor, &default.solver)
    );
    assert_eq!(
        from_file.plant.name_or_paper(),
        default.plant.name_or_paper()
    );
    assert_eq!(from_file.plant.x0_or_paper(), default.plant.x0_or_paper());
    assert_eq!(from_file.plant.w, default.plant.w);
    // With a user's model none of the paper's cost applies unless the file gives it.
    assert!(default.user_model_settings(&spec).cost.outputs.is_empty());
    assert!(default.user_model_settings(&spec).cost.inputs.is_empty());
    assert_eq!(from_file.user_model_settings(&spec).cost.outputs.len(), 1);
    let c = ExperimentConfig::from_toml(
        "[mpc]\nhorizon = 5\ncost = \"l1\"\n[plant]\nx0 = [1, 2, 3, 4, 5, 6]\n",
    )
    .unwrap();
    assert_eq!(c.mpc.settings.horizon, 5);
    assert_eq!(
        c.plant.x0_or_paper().resolve(6).unwrap(),
        vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    );
    assert!(c.plant.x0_or_paper().resolve(5).is_err());
    let err = ExperimentConfig::from_toml("[mpc]\nhorizn = 5\n").unwrap_err();
    // The parser's message (with the position) is the cause of "invalid experiment config".
    let cause = std::error::Error::source(&err).map(ToString::to_string);
    assert!(
        cause
            .as_deref()
            .unwrap_or("")
            .contains("unknown field `horizn`"),
        "{err}: {cause:?}"
    );
    let err = ExperimentConfig::from_toml("[mpc]\nhorizon = 0\n").unwrap_err();
    assert!(err.to_string().contains("`mpc.horizon`"), "{err}");
}

/// The paper's constant outside temperature is the special case of a disturbance series: the
/// same value from a CSV series gives the same closed loop, bit for bit (the forecast and the
/// plant see the same numbers); a series that changes drives the plant and the forecast.
#[test]
fn a_constant_series_is_the_constant_disturbance_and_a_varying_one_drives_the_loop() {
    use stlc::plant::DisturbanceSeries;
    let spec = spec_with(WARM_WATER, &[]);
    let series = |text: &str| DisturbanceSeries::from_reader(text.as_bytes(), "w.csv", &["w"]);
    let constant = Experiment::new(&spec, plant(), koopman(), config()).unwrap();
    let from_csv = Experiment::with_disturbances(
        &spec,
        plant(),
        koopman(),
        config(),
        series("t,w\n0,10\n1800,10\n").unwrap(),
    )
    .unwrap();
    let a = constant.run(&[15.0; 6]).unwrap().trace;
    let b = from_csv.run(&[15.0; 6]).unwrap().trace;
    assert_eq!(a.steps.len(), 21);
    assert_eq!(a.disturbance_names, ["w"]);
    for (sa, sb) in a.steps.iter().zip(&b.steps) {
        assert_eq!(
            (&sa.x, &sa.y, &sa.u, &sa.w, sa.status, sa.objective),
            (&sb.x, &sb.y, &sb.u, &sb.w, sb.status, sb.objective),
            "step {}",
            sa.step
        );
    }

    // Colder from 600 s on (linear between the rows): the plant sees each sample's value.
    let cooling = series("t,w\n0,10\n600,10\n1800,0\n").unwrap();
    let exp = Experiment::with_disturbances(&spec, plant(), koopman(), config(), cooling.clone())
        .unwrap();
    let c = exp.run(&[15.0; 6]).unwrap().trace;
    for s in &c.steps {
        assert_eq!(s.w, cooling.at(s.t_s).unwrap(), "step {}", s.step);
    }
    let m = exp.measurement(15, &c.steps[15].x).unwrap();
    assert_eq!(m.forecast.len(), 1);
    assert_eq!(m.forecast[0].len(), exp.controller().settings().horizon);
    assert!(
        m.forecast[0].windows(2).all(|w| w[1] < w[0]),
        "{:?}",
        m.forecast
    );
}

/// The observer sees every record of the trace, in order, as the loop makes it.
#[test]
fn the_observer_sees_every_record() {
    struct Recorder(Vec<StepRecord>);
    impl stlc::experiment::Observer for Recorder {
        fn observe(&mut self, record: &StepRecord) {
            self.0.push(record.clone());
        }
    }
    let spec = spec_with(WARM_WATER, &[]);
    let exp = Experiment::new(&spec, plant(), linear(), config()).unwrap();
    let mut seen = Recorder(Vec::new());
    let outcome = exp.run_observed(&[15.0; 6], &mut seen).unwrap();
    assert_eq!(seen.0, outcome.trace.steps);
    assert_eq!(seen.0.last().map(|s| s.status), Some(StepStatus::Planned));
}
