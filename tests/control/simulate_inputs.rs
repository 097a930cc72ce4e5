//! Careless inputs to `stlc simulate` and `stlc fit`: I/O errors exit 2 with the OS reason,
//! bad content exits 1 naming the file, the line and the column.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use crate::common::stlc_binary as stlc;
use std::path::PathBuf;
use std::process::Output;

/// Standard error with miette's line wrapping undone, lowercased, so that needles may span a
/// wrapped line.
fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr)
        .replace('│', " ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_lowercase()
}

fn tmp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlc-simulate-inputs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn assert_fails(args: &[&str], code: i32, needles: &[&str]) {
    let o = stlc(args);
    assert_eq!(o.status.code(), Some(code), "{args:?}: {}", stderr(&o));
    for n in needles {
        assert!(
            stderr(&o).contains(n),
            "{args:?}: no `{n}` in\n{}",
            stderr(&o)
        );
    }
}

#[test]
fn io_errors_exit_2_with_the_os_reason() {
    let dir = std::env::temp_dir();
    let d = dir.to_str().unwrap();
    assert_fails(
        &["simulate", "--inputs", "nosuch.csv"],
        2,
        &["nosuch.csv", "no such file"],
    );
    assert_fails(
        &["simulate", "--inputs", d],
        2,
        &["not a regular file (a directory)"],
    );
    assert_fails(
        &["simulate", "--plant", "plants/nosuch.toml"],
        2,
        &["nosuch.toml", "no such file"],
    );
    assert_fails(&["simulate", "--plant", d], 2, &["is a directory"]);
    assert_fails(
        &["fit", "--data", "nosuch.csv", "--out", "/tmp/p.json"],
        2,
        &["nosuch.csv", "no such file"],
    );
    assert_fails(
        &["fit", "--data", d, "--out", "/tmp/p.json"],
        2,
        &["directory"],
    );
    // A bare word is still looked up as a preset, with the list of presets.
    assert_fails(
        &["simulate", "--plant", "recnostructed"],
        1,
        &["unknown plant", "reconstructed"],
    );
}

#[test]
fn schedule_columns_are_checked() {
    let unknown = tmp("unknown.csv", "u,v\n1,2\n");
    assert_fails(
        &["simulate", "--inputs", unknown.to_str().unwrap()],
        1,
        &["unknown column `v`"],
    );
    let dup = tmp("dup.csv", "u,u\n1,2\n");
    assert_fails(
        &["simulate", "--inputs", dup.to_str().unwrap()],
        1,
        &["duplicated column `u`"],
    );
    let nan = tmp("nan.csv", "u,w\n1,10\nNaN,10\n");
    assert_fails(
        &["simulate", "--inputs", nan.to_str().unwrap()],
        1,
        &["line 3", "`nan` is not a finite number for `u`"],
    );
}

/// A `t` column is not ignored: it must match the period grid.
#[test]
fn schedule_time_column_must_match_the_period() {
    let good = tmp("good.csv", "t,u\n0,26.5\n60,26.5\n120,0\n");
    let o = stlc(&["simulate", "--inputs", good.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let off = tmp("off.csv", "t,u\n0,26.5\n30,26.5\n");
    assert_fails(
        &["simulate", "--inputs", off.to_str().unwrap()],
        1,
        &["line 3", "`t = 30` is not 60", "--period"],
    );
}

/// `--duration 100 s` at a 60 s period would run to 120 s: refused with both whole choices.
#[test]
fn duration_must_be_whole_periods() {
    assert_fails(
        &["simulate", "--duration", "100 s"],
        2,
        &[
            "not a whole number of periods",
            "`--duration 60 s`",
            "`--duration 120 s`",
        ],
    );
    assert_fails(
        &["simulate", "--duration", "1e12 s"],
        2,
        &["more than the 1000000 a run may have"],
    );
    let o = stlc(&["simulate", "--duration", "20 min"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// `--x0` takes one argument (a comma list): it no longer swallows the spec's path; negative
/// values need no `--`; NaN and inf are refused before they reach the solver.
#[test]
fn mpc_x0_is_one_finite_list() {
    let out = std::env::temp_dir().join(format!("stlc-x0-{}", std::process::id()));
    let out = out.to_str().unwrap();
    let o = stlc(&[
        "mpc",
        "--x0",
        "25",
        "specs/warm_water.stl",
        "--no-plots",
        "--out",
        out,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = stlc(&[
        "mpc",
        "--x0",
        "-5",
        "specs/warm_water.stl",
        "--no-plots",
        "--out",
        out,
    ]);
    // `-5` is read as a value, not as a flag: it reaches the plant's range check (water
    // below 0 degC is outside the warm-water plant's declared state range).
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("state `x1` = -5 degc is outside the plant's range [0, 100] degc"),
        "{}",
        stderr(&o)
    );
    assert_fails(
        &["mpc", "--x0", "nan", "specs/warm_water.stl", "--out", out],
        2,
        &["`nan` is not a finite number"],
    );
    assert_fails(
        &[
            "mpc",
            "--x0",
            "15,inf",
            "specs/warm_water.stl",
            "--out",
            out,
        ],
        2,
        &["`inf` is not a finite number"],
    );
}

/// A plant with two inputs: `--u` by name, a schedule with a column per input, and the trace
/// over every state, output, input and disturbance.
#[test]
fn simulate_takes_every_input_by_name() {
    let plant = "plants/quadruple-tank.toml";
    let common = ["--x0", "2,2,0.5,0.5", "--period", "15 s", "--w", "qd=0"];
    let mut args = vec![
        "simulate",
        "--plant",
        plant,
        "--u",
        "v2=3,v1=3",
        "--duration",
        "60 s",
    ];
    args.extend(common);
    let o = stlc(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t,h1,h2,h3,h4,y1,y2,v1,v2,qd");
    assert_eq!(lines.len(), 1 + 5);
    assert!(lines[1].ends_with(",3,3,0"), "{}", lines[1]);

    // The same inputs from a schedule: the same trace.
    let schedule = tmp("two-pumps.csv", "t,v1,v2\n0,3,3\n15,3,3\n30,3,3\n45,3,3\n");
    let mut args = vec![
        "simulate",
        "--plant",
        plant,
        "--inputs",
        schedule.to_str().unwrap(),
    ];
    args.extend(common);
    let from_schedule = stlc(&args);
    assert!(from_schedule.status.success(), "{}", stderr(&from_schedule));
    assert_eq!(String::from_utf8(from_schedule.stdout).unwrap(), text);

    // Every input needs a value, and a name must be an input's.
    let mut missing = vec!["simulate", "--plant", plant, "--u", "v1=3"];
    missing.extend(common);
    assert_fails(
        &missing,
        2,
        &["`--u` gives no value for the input `v2`", "v1=2.5,v2=2.5"],
    );
    let mut unknown = vec!["simulate", "--plant", plant, "--u", "v1=3,v3=1"];
    unknown.extend(common);
    assert_fails(&unknown, 2, &["the plant has no input `v3`", "`v1`, `v2`"]);
    let bad = tmp("bad-pumps.csv", "t,v1,pump\n0,3,3\n");
    let mut bad_args = vec![
        "simulate",
        "--plant",
        plant,
        "--inputs",
        bad.to_str().unwrap(),
    ];
    bad_args.extend(common);
    assert_fails(&bad_args, 1, &["an unknown column `pump`", "`v1`, `v2`"]);
}
