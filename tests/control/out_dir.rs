//! `--out` of `stlc mpc`: a failed run leaves no directory behind, and a reused directory
//! keeps no file of an earlier run that the new run did not write again (the user's own
//! files stay).
#![allow(clippy::unwrap_used)]

use crate::common::stlc_binary as stlc;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlc-out-dir-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn a_failed_run_leaves_no_directory() {
    let dir = scratch("failed");
    let o = stlc(&[
        "mpc",
        "specs/warm_water.stl",
        "--x0",
        "1e6",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("stlc::plant::out_of_range"), "{err}");
    assert!(err.contains("state `x1` = 1000000 degC"), "{err}");
    assert!(!dir.exists());
}

#[test]
fn a_reused_directory_keeps_no_stale_output() {
    let dir = scratch("reused");
    let d = dir.to_str().unwrap();
    let first = stlc(&[
        "mpc",
        "specs/warm_water.stl",
        "--compare-linear",
        "--out",
        d,
    ]);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    assert!(dir.join("trace_linear.csv").exists());
    let figures = names(&dir).iter().filter(|n| n.ends_with(".svg")).count();
    assert!(figures >= 4, "{:?}", names(&dir));
    std::fs::write(dir.join("my-notes.txt"), "mine").unwrap();

    let second = stlc(&["mpc", "specs/warm_water.stl", "--no-plots", "--out", d]);
    assert!(
        second.status.success(),
        "{}",
        String::from_utf8_lossy(&second.stderr)
    );
    let stdout = String::from_utf8_lossy(&second.stdout);
    assert!(stdout.contains("removed from an earlier run"), "{stdout}");
    assert!(stdout.contains("trace_linear.csv"), "{stdout}");
    assert_eq!(
        names(&dir),
        [".stlc-outputs", "my-notes.txt", "summary.json", "trace.csv"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `summary.json` records the spec's params as the run used them, `--param` overrides marked,
/// so that a result can be traced to its settings.
#[test]
fn the_summary_records_param_overrides() {
    let dir = scratch("params");
    let d = dir.to_str().unwrap();
    let o = stlc(&[
        "mpc",
        "specs/warm_water.stl",
        "--param",
        "t_start=480",
        "--no-plots",
        "--out",
        d,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let params = json["params"].as_array().unwrap();
    assert_eq!(params.len(), 1, "{params:?}");
    assert_eq!(params[0]["name"], "t_start");
    assert_eq!(params[0]["value"], 480.0);
    assert_eq!(params[0]["unit"], "s");
    assert_eq!(params[0]["overridden"], true);
    let _ = std::fs::remove_dir_all(&dir);
}
