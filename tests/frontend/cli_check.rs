//! `stlc check`, `stlc fmt` and `stlc explain` from the command line: exit codes, the JSON
//! schema, `--explain`, overrides. Most tests call `run` directly; a few run the binary.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use std::path::PathBuf;

use clap::Parser;
use stlc::cli::{Cli, run};

/// Runs a command line in-process: exit code (0, 1, 2) and stdout.
fn stlc(args: &[&str]) -> (u8, String) {
    let mut argv = vec!["stlc"];
    argv.extend_from_slice(args);
    let cli = match Cli::try_parse_from(argv) {
        Ok(cli) => cli,
        Err(e) => return (2, e.to_string()),
    };
    let mut out = Vec::new();
    let code = match run(&cli, &mut out) {
        Ok(exit) => exit.code(),
        Err(e) => e.exit_code,
    };
    (code, String::from_utf8(out).unwrap())
}

fn temp_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlc-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const WARM: &str = "specs/warm_water.stl";
/// A spec with one warning (the shipped spec allows its one lint).
const LINT: &str = "tests/fixtures/lint/strict_inequality.stl";

#[test]
fn exit_codes() {
    assert_eq!(stlc(&["check", "--color", "never", WARM]).0, 0);
    assert_eq!(
        stlc(&["check", "--color", "never", "--deny-warnings", WARM]).0,
        0
    );
    assert_eq!(
        stlc(&["check", "--color", "never", "--deny-warnings", LINT]).0,
        1
    );
    let bad = "tests/fixtures/check/unit_mismatch.stl";
    assert_eq!(stlc(&["check", "--color", "never", WARM, bad]).0, 1);
    assert_eq!(stlc(&["check", "no/such/file.stl"]).0, 2);
    assert_eq!(stlc(&["check"]).0, 2);
    assert_eq!(stlc(&["check", "--param", "oops", WARM]).0, 2);
    assert_eq!(stlc(&["check", "--end", "12", WARM]).0, 2);
}

#[test]
fn human_output_reports_and_summarises() {
    let (code, out) = stlc(&[
        "check",
        "--color",
        "never",
        "tests/fixtures/check/many_errors_sorted.stl",
    ]);
    assert_eq!(code, 1);
    assert!(out.contains("stlc::check::temperature_scale"), "{out}");
    assert!(
        out.ends_with("many_errors_sorted.stl: 4 errors, 0 warnings\n"),
        "{out}"
    );
    assert!(!out.contains('\u{1b}'), "colour with --color never");
}

#[test]
fn json_output_follows_the_schema() {
    let (code, out) = stlc(&[
        "check",
        "--format",
        "json",
        LINT,
        "tests/fixtures/check/unknown_param.stl",
    ]);
    assert_eq!(code, 0, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let diags = v["diagnostics"].as_array().unwrap();
    assert_eq!(diags.len(), 1);
    let d = &diags[0];
    for key in [
        "code", "severity", "message", "help", "file", "line", "column", "span",
    ] {
        assert!(d.get(key).is_some(), "missing `{key}` in {d}");
    }
    assert_eq!(d["code"], "stlc::lint::strict_inequality");
    assert_eq!(d["severity"], "warning");
    assert_eq!(d["file"], LINT);
    assert_eq!(d["line"], 4);
    assert_eq!(d["column"], 28);
    let offset = d["span"]["offset"].as_u64().unwrap() as usize;
    let len = d["span"]["length"].as_u64().unwrap() as usize;
    let text = std::fs::read_to_string(LINT).unwrap();
    assert_eq!(&text[offset..offset + len], "u > 0.001 kW");

    let (code, out) = stlc(&["check", "--format", "json", "--deny-warnings", LINT]);
    assert_eq!(code, 1);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["diagnostics"][0]["severity"], "error");
}

#[test]
fn explain_prints_horizons() {
    let (code, out) = stlc(&["check", "--color", "never", "--explain", WARM]);
    assert_eq!(code, 0);
    assert!(out.contains("spec `phi1`: horizon end"), "{out}");
    let f = temp_file(
        "h.stl",
        "period 60 s; output y : degC; spec a = always[0 s, 10 min] eventually[0 s, 2 min] (y > 1); spec b = historically[0 s, 5 min] (y >= 1);",
    );
    let (_, out) = stlc(&[
        "check",
        "--color",
        "never",
        "--explain",
        f.to_str().unwrap(),
    ]);
    assert!(
        out.contains("spec `a`: horizon 720 s (12 samples)"),
        "{out}"
    );
    assert!(
        out.contains("spec `b`: horizon 0 s (0 samples), looks back 300 s (5 samples)"),
        "{out}"
    );
    let (_, out) = stlc(&[
        "check",
        "--format",
        "json",
        "--explain",
        f.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["specs"][0]["horizon_samples"], 12);
    assert_eq!(v["specs"][0]["horizon_s"], 720.0);
}

#[test]
fn params_and_end_reach_the_checker() {
    let (code, out) = stlc(&["check", "--color", "never", "--param", "t_strat=300", WARM]);
    assert_eq!(code, 1);
    assert!(out.contains("did you mean `t_start`?"), "{out}");
    assert_eq!(stlc(&["check", "--param", "t_start=300", WARM]).0, 0);
    let (code, out) = stlc(&["check", "--color", "never", "--param", "t_start=90", WARM]);
    assert_eq!(code, 1);
    assert!(out.contains("not_multiple_of_period"), "{out}");
    let f = temp_file(
        "e.stl",
        "period 60 s; output y : degC; spec a = always[0 s, 2 h] (y >= 1);",
    );
    let (code, out) = stlc(&[
        "check",
        "--color",
        "never",
        "--end",
        "1h",
        f.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    assert!(out.contains("horizon_exceeds_end"), "{out}");
}

#[test]
fn fmt_check_and_write() {
    let f = temp_file(
        "f.stl",
        "period   60 s;\noutput y:degC;\nspec a = always[0 s,end](y>=1);\n",
    );
    let path = f.to_str().unwrap();
    let (code, out) = stlc(&["fmt", "--check", path]);
    assert_eq!((code, out.contains("would reformat")), (1, true));
    let (code, printed) = stlc(&["fmt", path]);
    assert_eq!(code, 0);
    assert_eq!(
        printed,
        "period 60 s;\noutput y : degC;\nspec a = always[0 s, end] (y >= 1);\n"
    );
    assert_eq!(stlc(&["fmt", "--write", path]).0, 0);
    assert_eq!(std::fs::read_to_string(&f).unwrap(), printed);
    assert_eq!(stlc(&["fmt", "--check", path]).0, 0);
    let bad = temp_file("b.stl", "period 60 s; spec a = ;");
    assert_eq!(stlc(&["fmt", bad.to_str().unwrap()]).0, 1);
    assert_eq!(stlc(&["fmt", "--check", "--write", path]).0, 2);
}

#[test]
fn explain_subcommand() {
    let (code, out) = stlc(&["explain"]);
    assert_eq!(code, 0);
    // One code line and one summary line per lint, the summary being the first sentence of
    // the doc's "What it does" section (whole, not a heading, not a code line).
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 2 * stlc::check::lint::LINTS.len(), "{out}");
    for (pair, (code, _)) in lines.chunks(2).zip(stlc::check::lint::LINTS) {
        assert_eq!(pair[0], *code);
        let summary = pair[1].strip_prefix("    ").unwrap();
        assert!(
            summary.len() > 10
                && summary.ends_with('.')
                && !summary.starts_with('#')
                && !summary.starts_with("stlc::"),
            "{code}: summary `{summary}`"
        );
    }
    let (code, out) = stlc(&["explain", "stlc::lint::unused_declaration"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("## What it does")
            && out.contains("## Why is this bad?")
            && out.contains("## Example")
    );
    assert_eq!(stlc(&["explain", "nope"]).0, 2);
}

#[test]
fn every_lint_is_documented() {
    for (code, doc) in stlc::check::lint::LINTS {
        for section in ["## What it does", "## Why is this bad?", "## Example"] {
            assert!(doc.contains(section), "{code} lacks {section}");
        }
    }
}

/// Every command's `--help` speaks in flags, values and files: no rustdoc link (`` [`Type`] ``)
/// or Rust path (`module::item`) of a doc comment that clap took as help text reaches a user.
#[test]
fn no_help_text_shows_rust_paths() {
    use clap::CommandFactory;
    let mut cli = Cli::command();
    cli.build();
    let mut seen = 0;
    for sub in cli.get_subcommands_mut() {
        let name = sub.get_name().to_owned();
        let help = sub.render_long_help().to_string();
        seen += 1;
        assert!(
            !help.contains("[`"),
            "`stlc {name} --help` has a rustdoc link:\n{help}"
        );
        let path = help
            .split(|c: char| c.is_whitespace() || "`()[],;".contains(c))
            .find(|w| {
                w.split_once("::").is_some_and(|(a, b)| {
                    // `stlc::koopman::zero_row` is a diagnostic code, which users do see.
                    a != "stlc" && !a.is_empty() && !b.is_empty()
                })
            });
        assert!(
            path.is_none(),
            "`stlc {name} --help` shows {path:?}:\n{help}"
        );
    }
    assert!(seen >= 10, "{seen} subcommands");
}

mod binary {
    use insta_cmd::{assert_cmd_snapshot, get_cargo_bin};
    use std::process::Command;

    fn stlc() -> Command {
        let mut c = Command::new(get_cargo_bin("stlc"));
        c.env("NO_COLOR", "1");
        c
    }

    #[test]
    fn check_warm_water() {
        assert_cmd_snapshot!(stlc().args(["check", "--explain", "specs/warm_water.stl"]));
    }

    #[test]
    fn check_errors_exit_1() {
        assert_cmd_snapshot!(stlc().args(["check", "tests/fixtures/check/many_errors_sorted.stl"]));
    }

    #[test]
    fn check_missing_file_exits_2() {
        assert_cmd_snapshot!(stlc().args(["check", "tests/fixtures/none.stl"]));
    }

    #[test]
    fn check_json() {
        assert_cmd_snapshot!(stlc().args([
            "check",
            "--format",
            "json",
            "tests/fixtures/lint/unused_declaration.stl"
        ]));
    }
}
