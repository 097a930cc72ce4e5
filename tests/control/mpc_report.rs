//! Reports and figures of a closed-loop trace built by hand: the files exist, the CSV has the
//! documented header, the JSON parses, PNG and SVG are written with the embedded font.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use std::path::PathBuf;

use stlc::check::{CheckOptions, check_source};
use stlc::experiment::config::ExperimentConfig;
use stlc::experiment::figures;
use stlc::experiment::report::{self, Summary, TerminationReport};
use stlc::experiment::{ClosedLoopTrace, StepRecord, StepStatus};
use stlc::plot;
use stlc::span::Source;

const WARM_WATER: &str = include_str!("../../specs/warm_water.stl");

/// The figure context of a spec, with the cost reference of the paper.
fn context(spec_text: &str) -> plot::FigureContext {
    let spec = check_source(&Source::new("s.stl", spec_text), &CheckOptions::default())
        .spec
        .unwrap();
    let labels = (1..=6).map(|j| format!("x{j}")).collect();
    plot::FigureContext::from_spec(&spec, "the test plant", Some(40.0), labels, "degC").unwrap()
}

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
                y: vec![y],
                u: vec![if k % 3 == 0 { 0.005 } else { 21.2 }],
                w: vec![10.0],
                status: if k == 20 {
                    StepStatus::Planned
                } else {
                    StepStatus::Optimal
                },
                objective: Some(1.0e4),
                build_s: 1e-4,
                solve_s: 1e-3,
                plan_s: 1.2e-3,
                rows: 40,
                binaries: 10,
                solves: 2,
                y_min_between: (k < 20).then(|| vec![y - 0.1]),
                y_max_between: (k < 20).then(|| vec![y + 0.1]),
                predicted_robustness: None,
                infeasibility: None,
                // Step 5 took longer than its period: the `overrun` column says so.
                overrun: (k == 5).then_some(stlc::mpc::StepOverrun {
                    sample: 5,
                    elapsed_s: 61.0,
                    budget_s: 60.0,
                }),
                problem: None,
            }
        })
        .collect();
    let names = |n: &[&str]| n.iter().map(|s| (*s).to_owned()).collect();
    ClosedLoopTrace {
        period_s: 60.0,
        input_names: names(&["u"]),
        output_names: names(&["y"]),
        state_names: (1..=6).map(|i| format!("x{i}")).collect(),
        disturbance_names: names(&["w"]),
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
        "t,x1,x2,x3,x4,x5,x6,y,u,w,status,objective,build_ms,solve_ms,rows,binaries,solves,y_min_between,predicted_robustness,overrun"
    );
    assert_eq!(text.lines().count(), 22);
    let overrun: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap())
        .collect();
    assert_eq!(overrun.iter().filter(|&&c| c == "1").count(), 1);
    assert_eq!(overrun[5], "1", "step 5 overran its period");

    let summary = Summary {
        spec: "specs/warm_water.stl".into(),
        predictor: "test".into(),
        params: vec![report::ParamReport {
            name: "t_start".into(),
            value: 300.0,
            unit: Some("s".into()),
            overridden: true,
        }],
        settings: ExperimentConfig::default(),
        termination: TerminationReport::HorizonReached,
        plant_verdicts: vec![report::SpecVerdict {
            name: "phi1".into(),
            satisfied: true,
            robustness: f64::INFINITY,
        }],
        y_min_between: tr.y_min_between(0),
        y_min_constrained: None,
        y_min_between_constrained: None,
        energy: tr.energy_hours(0),
        infeasible_steps: vec![],
        fallback_steps: vec![],
        overrun_steps: tr.overrun_steps(),
        timing: report::timing_of(&tr, 0.02),
    };
    report::write_summary_json(&dir.join("summary.json"), &summary).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["plant_verdicts"][0]["robustness"], "inf");
    assert_eq!(json["settings"]["mpc"]["horizon"], 10);
    assert_eq!(json["params"][0]["name"], "t_start");
    assert_eq!(json["params"][0]["overridden"], true);
    assert_eq!(json["overrun_steps"][0], 5);
    let human = report::render_summary(&summary, "K-MPC");
    assert!(human.contains("phi1   satisfied"), "{human}");
    assert!(
        human.contains("warning: steps that took longer than the sampling period: [5]"),
        "{human}"
    );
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

    let ctx = context(WARM_WATER);
    let files = figures::write_closed_loop_figures(&dir, &tr, &ctx).unwrap();
    let files2 = figures::write_comparison_figures(&dir, &tr, &tr, &ctx).unwrap();
    let names: Vec<String> = files
        .iter()
        .chain(&files2)
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "fig2_states.svg",
            "fig2_states.png",
            "fig3_output_input.svg",
            "fig3_output_input.png",
            "fig4_compare_output.svg",
            "fig4_compare_output.png",
            "fig5_compare_input.svg",
            "fig5_compare_input.png",
        ]
    );
    for pair in files.iter().chain(&files2).collect::<Vec<_>>().chunks(2) {
        let svg = std::fs::read_to_string(pair[0]).unwrap();
        // Each figure draws its time axis and a line per plotted signal.
        assert!(svg.contains("time [s]"), "{}", pair[0].display());
        assert!(svg.contains("<polyline"), "{}", pair[0].display());
        // The PNG is the same figure: a PNG of the SVG's size.
        let png = std::fs::read(pair[1]).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{}", pair[1].display());
        let dimension = |at: usize| u32::from_be_bytes(png[at..at + 4].try_into().unwrap());
        let size = format!("width=\"{}\" height=\"{}\"", dimension(16), dimension(20));
        assert!(svg.contains(&size), "{} is not {size}", pair[0].display());
    }
    let states = std::fs::read_to_string(&files[0]).unwrap();
    for label in &ctx.state_labels {
        assert!(states.contains(label.as_str()), "no `{label}` in Fig. 2");
    }
    let compare = std::fs::read_to_string(&files2[0]).unwrap();
    assert!(compare.contains("K-MPC") && compare.contains("L-MPC"));
}

#[test]
fn unwritable_figure_directory_is_a_typed_error() {
    let missing = scratch("plot-missing").join("no").join("such").join("dir");
    let err =
        figures::write_closed_loop_figures(&missing, &trace(), &context(WARM_WATER)).unwrap_err();
    match err {
        plot::PlotError::Draw { path, .. } => assert!(path.ends_with("fig2_states.svg"), "{path}"),
        other => panic!("unexpected error: {other}"),
    }
}

/// The lines the figures draw come from the spec: phi1's bound at its value from its window's
/// start, phi2's two bands over the whole run; the cost reference is labelled as such.
#[test]
fn figure_guides_come_from_the_spec() {
    let ctx = context(WARM_WATER);
    let y = plot::guides(&ctx.output_bands, &ctx.output, ctx.period_s, 1200.0);
    assert_eq!(
        y,
        vec![plot::Guide {
            value: 40.0,
            from_s: 420.0,
            to_s: 1200.0,
            label: "phi1: y >= 40 degC from 420 s".to_owned(),
            lower: true,
        }]
    );
    let u = plot::guides(&ctx.input_bands, &ctx.input, ctx.period_s, 1200.0);
    let values: Vec<(f64, f64, f64, &str)> = u
        .iter()
        .map(|g| (g.value, g.from_s, g.to_s, g.label.as_str()))
        .collect();
    assert_eq!(
        values,
        vec![
            (0.001, 0.0, 1200.0, "phi2: 0.001 < u < 0.01 kW (one of)"),
            (0.01, 0.0, 1200.0, ""),
            (21.2, 0.0, 1200.0, "phi2: 21.2 <= u <= 26.5 kW (one of)"),
            (26.5, 0.0, 1200.0, ""),
        ]
    );
}

/// The SVGs say what the spec says: with `y >= 42 degC` the output panel is labelled 42, not
/// the cost reference's 40; the input panel carries phi2's bands; softened steps are marked;
/// compared runs are told apart and the margin panel is there.
#[test]
fn figures_are_drawn_from_the_spec() {
    let dir = scratch("plot-spec");
    let spec = WARM_WATER.replace("y >= 40 degC", "y >= 42 degC");
    let ctx = context(&spec);
    let mut tr = trace();
    tr.steps[4].status = StepStatus::Softened { violation: 0.01 };
    tr.steps[5].status = StepStatus::Softened { violation: 0.02 };
    figures::write_closed_loop_figures(&dir, &tr, &ctx).unwrap();
    figures::write_comparison_figures(&dir, &tr, &tr, &ctx).unwrap();
    let fig3 = std::fs::read_to_string(dir.join("fig3_output_input.svg")).unwrap();
    assert!(
        fig3.contains("phi1: y &gt;= 42 degC from 420 s"),
        "no phi1 bound in Fig. 3"
    );
    assert!(
        !fig3.contains("y &gt;= 40"),
        "a 40 degC bound the spec does not have"
    );
    assert!(
        fig3.contains("cost reference 40 degC"),
        "the reference is not labelled"
    );
    assert!(
        fig3.contains("phi2: 21.2 &lt;= u &lt;= 26.5 kW (one of)"),
        "no on band"
    );
    assert!(
        fig3.contains("phi2: 0.001 &lt; u &lt; 0.01 kW (one of)"),
        "no off band"
    );
    assert!(
        fig3.contains("softened step (2)"),
        "softened steps not marked"
    );
    assert!(
        fig3.contains("margin of y above 42 degC (phi1)"),
        "no margin panel"
    );
    assert!(
        fig3.contains("output y of the test plant"),
        "title not from the spec"
    );
    assert!(
        fig3.contains("y [degC]") && fig3.contains("u [kW]"),
        "axis labels"
    );
    let fig4 = std::fs::read_to_string(dir.join("fig4_compare_output.svg")).unwrap();
    assert!(fig4.contains("K-MPC: softened step (2)") && fig4.contains("L-MPC: softened step (2)"));
    assert!(
        fig4.contains("margin of y above 42 degC"),
        "no margin panel in Fig. 4"
    );
    let fig5 = std::fs::read_to_string(dir.join("fig5_compare_input.svg")).unwrap();
    assert!(fig5.contains("phi2: 21.2 &lt;= u &lt;= 26.5 kW (one of)"));
    let fig2 = std::fs::read_to_string(dir.join("fig2_states.svg")).unwrap();
    assert!(fig2.contains("states of the test plant") && fig2.contains("state [degC]"));
}

/// A run over several named signals, as the two-zone building's: two inputs, two outputs that
/// are also the plant's states, one disturbance; three samples, the last a measurement.
fn two_zone_trace() -> ClosedLoopTrace {
    let names = |n: &[&str]| n.iter().map(|s| (*s).to_owned()).collect();
    let steps = (0..=2)
        .map(|k| {
            let last = k == 2;
            let t = 16.0 + f64::from(k);
            StepRecord {
                step: k as usize,
                t_s: 600.0 * f64::from(k),
                x: vec![t, t + 1.0],
                y: vec![t, t + 1.0],
                u: if last {
                    vec![f64::NAN; 2]
                } else {
                    vec![3.0, 2.0]
                },
                w: vec![-2.0],
                status: if last {
                    StepStatus::Planned
                } else {
                    StepStatus::Optimal
                },
                objective: (!last).then_some(5.0),
                build_s: 1e-4,
                solve_s: 2e-4,
                plan_s: if last { 0.0 } else { 5e-4 },
                rows: 10,
                binaries: 4,
                solves: 3,
                y_min_between: (!last).then(|| vec![t - 0.5, t + 0.5]),
                y_max_between: (!last).then(|| vec![t + 1.0, t + 2.0]),
                predicted_robustness: Some(0.5),
                infeasibility: None,
                overrun: None,
                problem: None,
            }
        })
        .collect();
    ClosedLoopTrace {
        period_s: 600.0,
        input_names: names(&["q1", "q2"]),
        output_names: names(&["t1", "t2"]),
        state_names: names(&["t1", "t2"]),
        disturbance_names: names(&["t_out"]),
        steps,
    }
}

/// `trace.csv` of several signals: the plant's names, prefixed by their role where the plant
/// uses a name twice (states measured as outputs of the same name), and one minimum between
/// samples per output; `signals.csv` of the same trace, its final row a measurement.
#[test]
fn csv_columns_of_a_multi_signal_trace_are_the_plants_names() {
    let dir = scratch("report-mimo");
    let tr = two_zone_trace();
    report::write_trace_csv(&dir.join("trace.csv"), &tr).unwrap();
    let text = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "t,x:t1,x:t2,y:t1,y:t2,q1,q2,t_out,status,objective,build_ms,solve_ms,rows,binaries,\
         solves,t1_min_between,t2_min_between,predicted_robustness,overrun"
    );
    assert_eq!(
        lines[1],
        "0,16,17,16,17,3,2,-2,optimal,5,0.1000,0.2000,10,4,3,15.5,16.5,0.5,0"
    );
    assert_eq!(
        lines[3],
        "1200,18,19,18,19,3,2,-2,planned,,0.1000,0.2000,10,4,3,,,0.5,0"
    );

    report::write_signals_csv(&dir.join("signals.csv"), &tr).unwrap();
    let text = std::fs::read_to_string(dir.join("signals.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "t,x:t1,x:t2,y:t1,y:t2,q1,q2,t_out,status,plan_ms,solve_ms"
    );
    assert_eq!(lines[1], "0,16,17,16,17,3,2,-2,optimal,0.5000,0.2000");
    assert_eq!(lines[3], "1200,18,19,18,19,3,2,-2,end,,");
    assert_eq!(lines.len(), 4);

    // Energy per input over the applied periods, in kWh: 3 kW and 2 kW for two 10-minute
    // periods.
    assert!((tr.energy_hours(0) - 1.0).abs() < 1e-12);
    assert!((tr.energy_hours(1) - 2.0 / 3.0).abs() < 1e-12);
    assert_eq!(tr.applied_steps(), 2);
    assert_eq!(tr.y_min_between(1), Some(16.5));
}
