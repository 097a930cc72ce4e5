//! `stlc compile` end to end: arguments, outputs, exit codes and diagnostics.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use std::path::PathBuf;

use clap::Parser;
use stlc::cli::{Cli, Exit, run};

fn manifest(path: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join(path)
        .display()
        .to_string()
}

fn compile(args: &[&str]) -> (Result<Exit, stlc::cli::CliError>, String) {
    let cli = Cli::try_parse_from(["stlc", "compile"].iter().chain(args)).unwrap();
    let mut out = Vec::new();
    let result = run(&cli, &mut out);
    (result, String::from_utf8(out).unwrap())
}

#[test]
fn warm_water_listing_with_stats() {
    let spec = manifest("specs/warm_water.stl");
    let (result, out) = compile(&[&spec, "--horizon", "10", "--stats"]);
    assert_eq!(result.unwrap(), Exit::Success);
    assert!(out.contains("phi1.ge0.t7: y_7 >= 40"), "{out}");
    assert!(
        out.contains("\\ spec phi1: 4 rows, 4 nonzeros, 0 binary"),
        "{out}"
    );
    assert!(
        out.contains("\\ spec phi2: 33 rows, 66 nonzeros, 11 binary"),
        "{out}"
    );
    assert!(out.contains("\\ big-M: 0.001100 ..= 26.490100"), "{out}");
}

#[test]
fn end_and_param_and_robust_lp_to_file() {
    let spec = manifest("specs/warm_water.stl");
    let file = std::env::temp_dir().join(format!("stlc-cli-{}.lp", std::process::id()));
    let (result, out) = compile(&[
        &spec,
        "--horizon",
        "10",
        "--end",
        "1200 s",
        "--param",
        "t_start=300",
        "--encoding",
        "robust",
        "--emit",
        "lp",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert_eq!(result.unwrap(), Exit::Success);
    assert!(out.is_empty());
    let lp = std::fs::read_to_string(&file).unwrap();
    std::fs::remove_file(&file).unwrap();
    assert!(lp.contains("end sample 20"), "{lp}");
    assert!(
        lp.starts_with("\\ stlc compile") && lp.contains("Maximize\n obj: rho\n"),
        "{lp}"
    );
    // t_start = 300 s is sample 5.
    assert!(
        lp.contains("phi1.ge0.t5:") && !lp.contains("phi1.ge0.t4:"),
        "{lp}"
    );
}

#[test]
fn min_robustness_requires_robust() {
    let spec = manifest("specs/warm_water.stl");
    let (result, _) = compile(&[&spec, "--horizon", "3", "--min-robustness", "-1"]);
    assert_eq!(result.unwrap_err().exit_code, 2);
    let (result, out) = compile(&[
        &spec,
        "--horizon",
        "3",
        "--encoding",
        "robust",
        "--min-robustness",
        "0.5",
        "--emit",
        "mps",
    ]);
    assert_eq!(result.unwrap(), Exit::Success);
    assert!(out.contains(" LO BND rho 0.5"), "{out}");
    assert!(!out.contains("OBJSENSE"), "{out}");
}

#[test]
fn unbounded_signal_is_reported_with_its_code() {
    let spec = manifest("tests/fixtures/compile/errors/unbounded.stl");
    let (result, _) = compile(&[&spec, "--horizon", "4"]);
    let err = result.unwrap_err();
    assert_eq!(err.exit_code, 1);
    let rendered = format!("{:?}", err.report);
    assert!(
        rendered.contains("stlc::lower::unbounded_signal"),
        "{rendered}"
    );
    assert!(rendered.contains("speed"), "{rendered}");
}

#[test]
fn missing_file_is_a_usage_error() {
    let (result, _) = compile(&["/nonexistent/spec.stl", "--horizon", "4"]);
    assert_eq!(result.unwrap_err().exit_code, 2);
}

/// The whole binary: exit code, stdout and stderr (lints, diagnostics) together.
mod binary {
    use insta_cmd::{assert_cmd_snapshot, get_cargo_bin};
    use std::process::Command;

    fn stlc() -> Command {
        let mut c = Command::new(get_cargo_bin("stlc"));
        c.current_dir(env!("CARGO_MANIFEST_DIR"));
        c.env("NO_COLOR", "1");
        c
    }

    #[test]
    fn warm_water_lp_with_stats() {
        assert_cmd_snapshot!(stlc().args([
            "compile",
            "specs/warm_water.stl",
            "--horizon",
            "2",
            "--emit",
            "lp",
            "--stats"
        ]));
    }

    #[test]
    fn unbounded_signal() {
        assert_cmd_snapshot!(stlc().args([
            "compile",
            "tests/fixtures/compile/errors/unbounded.stl",
            "--horizon",
            "4"
        ]));
    }
}

#[test]
fn sample_counts_beyond_memory_are_usage_errors() {
    // Both used to abort on the allocation of columns (horizon) or window items (end).
    let spec = manifest("specs/warm_water.stl");
    assert!(Cli::try_parse_from(["stlc", "compile", &spec, "--horizon", "4000000000"]).is_err());
    assert!(Cli::try_parse_from(["stlc", "compile", &spec, "--horizon", "100000"]).is_ok());
    let (result, _) = compile(&[&spec, "--horizon", "10", "--end", "1e9 s"]);
    let err = result.unwrap_err();
    assert_eq!(err.exit_code, 2);
    assert_eq!(
        err.report.code().map(|c| c.to_string()).as_deref(),
        Some("stlc::compile::end_too_long")
    );
}
