//! Reports and figures of a closed-loop trace built by hand: the files exist, the CSV has the
//! documented header, the JSON parses, PNG and SVG are written with the embedded font.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use std::path::PathBuf;

use stlc::experiment::config::ExperimentConfig;
use stlc::experiment::plot;
use stlc::experiment::report::{self, Summary, TerminationReport};
use stlc::experiment::{ClosedLoopTrace, StepRecord, StepStatus};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlc-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn trace() -> ClosedLoopTrace {
    let steps = (0..=20)
        .map(|k| {
            let t = 60.0 * f64::from(k);
            let y = 15.0 + 30.0 * (1.0 - (-t / 300.0).exp());
            StepRecord {
                step: k as usize,
                t_s: t,
                x: (0..6).map(|j| y + f64::from(j)).collect(),
                y,
                u: if k % 3 == 0 { 0.005 } else { 21.2 },
                w: 10.0,
                status: if k == 20 {
                    StepStatus::Planned
                } else {
                    StepStatus::Optimal
                },
                objective: Some(1.0e4),
                build_s: 1e-4,
                solve_s: 1e-3,
                rows: 40,
                binaries: 10,
                solves: 2,
                y_min_between: (k < 20).then_some(y - 0.1),
            }
        })
        .collect();
    ClosedLoopTrace {
        period_s: 60.0,
        state_names: (1..=6).map(|i| format!("x{i}")).collect(),
        steps,
    }
}

#[test]
fn trace_csv_summary_and_figures() {
    let dir = scratch("report");
    let tr = trace();
    report::write_trace_csv(&dir.join("trace.csv"), &tr).unwrap();
    let text = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let header = text.lines().next().unwrap();
    assert_eq!(
        header,
        "t,x1,x2,x3,x4,x5,x6,y,u,w,status,objective,build_ms,solve_ms,rows,binaries,solves,y_min_between"
    );
    assert_eq!(text.lines().count(), 22);

    let summary = Summary {
        spec: "specs/warm_water.stl".into(),
        predictor: "test".into(),
        settings: ExperimentConfig::default(),
        termination: TerminationReport::HorizonReached,
        plant_verdicts: vec![report::SpecVerdict {
            name: "phi1".into(),
            satisfied: true,
            robustness: f64::INFINITY,
        }],
        y_min_between: tr.y_min_between(),
        y_min_constrained: None,
        y_min_between_constrained: None,
        energy: tr.energy(),
        infeasible_steps: vec![],
        timing: report::timing_of(&tr, 0.02),
    };
    report::write_summary_json(&dir.join("summary.json"), &summary).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["plant_verdicts"][0]["robustness"], "inf");
    assert_eq!(json["settings"]["mpc"]["horizon"], 10);
    let human = report::render_summary(&summary, "K-MPC");
    assert!(human.contains("phi1   satisfied"), "{human}");
    // No constrained window: the whole-run minimum is all there is, labelled as such.
    assert!(
        human.contains("min y between samples over the whole run (integrator): 14.900"),
        "{human}"
    );
    // With a window, only the window's minimum is printed (the JSON keeps both).
    let windowed = Summary {
        y_min_constrained: Some(40.5),
        y_min_between_constrained: Some(40.25),
        ..summary.clone()
    };
    let human = report::render_summary(&windowed, "K-MPC");
    assert!(
        human.contains("min y between samples where phi-constrained (integrator): 40.2500"),
        "{human}"
    );
    assert!(!human.contains("whole run"), "{human}");

    let files = plot::write_closed_loop_figures(&dir, &tr, 40.0, 420.0).unwrap();
    let files2 = plot::write_comparison_figures(&dir, &tr, &tr, 40.0, 420.0).unwrap();
    for f in files.iter().chain(&files2) {
        assert!(
            std::fs::metadata(f).unwrap().len() > 1000,
            "{}",
            f.display()
        );
    }
}

#[test]
fn unwritable_figure_directory_is_a_typed_error() {
    let missing = scratch("plot-missing").join("no").join("such").join("dir");
    let err = plot::write_closed_loop_figures(&missing, &trace(), 40.0, 420.0).unwrap_err();
    match err {
        plot::PlotError::Draw { path, .. } => assert!(path.ends_with("fig2_states.svg"), "{path}"),
        other => panic!("unexpected error: {other}"),
    }
}
