//! `stlc sweep` and `stlc mpc` through the CLI entry point, with a linearized predictor file
//! (fast to build) and a one-cell grid.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use std::path::PathBuf;

use clap::Parser;
use stlc::cli::{Cli, Exit, run};
use stlc::experiment::{ExperimentConfig, setup};

/// The paper's spec.
const SPEC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl");

/// A scratch directory holding a linearized predictor file, and the CLI runs that use both.
struct Fixture {
    dir: PathBuf,
    predictor: String,
}

impl Fixture {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("stlc-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let config = ExperimentConfig::default();
        let plant = setup::load_plant(&config).unwrap();
        let p = setup::fit_linearized(&plant, &config, 60.0).unwrap();
        let path = dir.join("linear.json");
        p.save(&path).unwrap();
        Fixture {
            predictor: path.display().to_string(),
            dir,
        }
    }

    /// Where a run writes its files.
    fn out(&self) -> PathBuf {
        self.dir.join("out")
    }

    /// `stlc <command> specs/warm_water.stl --predictor <file> <args>...`, parsed.
    fn cli(&self, command: &str, args: &[&str]) -> Cli {
        let head = ["stlc", command, SPEC, "--predictor", &self.predictor];
        Cli::try_parse_from(head.iter().chain(args)).unwrap()
    }
}

#[test]
fn sweep_one_cell_writes_table2() {
    let fx = Fixture::new("sweep");
    let out = fx.out();
    let cli = fx.cli(
        "sweep",
        &[
            "--x0-grid",
            "30",
            "--grid-values",
            "540",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let mut stdout = Vec::new();
    assert_eq!(run(&cli, &mut stdout).unwrap(), Exit::Success);
    let text = String::from_utf8(stdout).unwrap();
    assert!(
        text.contains("agreement with the paper: 1/1 cells"),
        "{text}"
    );
    let csv = std::fs::read_to_string(out.join("table2.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "x0,t_start,k0_feasible,loop_feasible,plant_satisfied"
    );
    assert!(lines.next().unwrap().starts_with("30,540,1,"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("table2.json")).unwrap()).unwrap();
    assert_eq!(json["cells"].as_array().unwrap().len(), 1);
}

#[test]
fn sweep_rejects_an_unknown_parameter() {
    let fx = Fixture::new("sweep-param");
    let cli = fx.cli("sweep", &["--grid-param", "t_stop", "--quiet"]);
    let err = run(&cli, &mut Vec::new()).unwrap_err();
    assert_eq!(err.exit_code, 1);
    let rendered = format!("{:?}", err.report);
    assert!(rendered.contains("no parameter `t_stop`"), "{rendered}");
    assert!(rendered.contains("`param t_stop = ...;`"), "{rendered}");
}

#[test]
fn mpc_cli_writes_trace_summary_and_figures() {
    let fx = Fixture::new("mpc-cli");
    let out = fx.out();
    let cli = fx.cli(
        "mpc",
        &[
            "--x0",
            "30",
            "--param",
            "t_start=540",
            "--cost",
            "l1",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let mut stdout = Vec::new();
    let exit = run(&cli, &mut stdout).unwrap();
    let text = String::from_utf8(stdout).unwrap();
    assert!(text.contains("closed loop: reached the end"), "{text}");
    // The exit status is the plant's verdicts: success exactly when every spec held.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let verdicts = summary["plant_verdicts"].as_array().unwrap();
    assert!(!verdicts.is_empty(), "{summary}");
    let held = verdicts.iter().all(|v| v["satisfied"] == true);
    let expected = if held { Exit::Success } else { Exit::Failure };
    assert_eq!(exit, expected, "{text}");
    for f in [
        "trace.csv",
        "summary.json",
        "fig2_states.png",
        "fig3_output_input.svg",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
}
