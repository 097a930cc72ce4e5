//! `stlc monitor` on hostile inputs (a device, a FIFO, `--full` naming an input, a
//! duplicated column, a line without end) and `stlc monitor --follow` in a pipeline and on
//! a file being appended to, through the real binary: exit codes, messages, output lines.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn stlc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stlc"))
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/monitor")
        .join(name)
}

/// A fresh directory under the target directory for one test.
fn scratch(test: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("online_cli_{test}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Standard error with miette's line wrapping undone: one space between words.
fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr)
        .split_whitespace()
        .filter(|w| *w != "│")
        .collect::<Vec<_>>()
        .join(" ")
}

fn run(args: &[&str]) -> Output {
    stlc().args(args).stdin(Stdio::null()).output().unwrap()
}

fn spec() -> String {
    fixture("simple.stl").display().to_string()
}

#[test]
fn a_device_is_refused_with_exit_2() {
    let o = run(&["monitor", &spec(), "--trace", "/dev/zero"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("stlc::monitor::not_regular_file"), "{err}");
    assert!(
        err.contains("the trace `/dev/zero` is a character device, not a regular file"),
        "{err}"
    );
}

#[test]
fn a_fifo_is_refused_without_blocking() {
    let dir = scratch("fifo");
    let fifo = dir.join("trace.csv");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    // Opening a FIFO for reading would block until a writer comes: the check must not.
    let o = run(&["monitor", &spec(), "--trace", fifo.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is a FIFO (named pipe), not a regular file"));
}

#[test]
fn full_naming_the_trace_or_the_spec_is_refused_and_the_input_kept() {
    let dir = scratch("full");
    let trace = dir.join("trace.csv");
    std::fs::copy(fixture("simple.csv"), &trace).unwrap();
    let before = std::fs::read(&trace).unwrap();
    let link = dir.join("link.csv");
    std::os::unix::fs::symlink(&trace, &link).unwrap();
    let hard = dir.join("hard.csv");
    std::fs::hard_link(&trace, &hard).unwrap();
    let spec_copy = dir.join("simple.stl");
    std::fs::copy(fixture("simple.stl"), &spec_copy).unwrap();
    let t = trace.to_str().unwrap();
    let dotted = format!("{}/./trace.csv", dir.display());
    for full in [t, link.to_str().unwrap(), hard.to_str().unwrap(), &dotted] {
        let o = run(&["monitor", &spec(), "--trace", t, "--full", full]);
        assert_eq!(o.status.code(), Some(2), "--full {full}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(
            err.contains("stlc::monitor::full_overwrites_input"),
            "{err}"
        );
        assert!(
            err.contains(&format!("`--full {full}` would overwrite the trace `{t}`")),
            "{err}"
        );
    }
    let s = spec_copy.to_str().unwrap();
    let o = run(&["monitor", s, "--trace", t, "--full", s]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("would overwrite the spec"));
    assert_eq!(std::fs::read(&trace).unwrap(), before);
    assert!(
        std::fs::read_to_string(&spec_copy)
            .unwrap()
            .contains("spec safe")
    );
    // Another file is written as before.
    let out = dir.join("out.csv");
    let o = run(&[
        "monitor",
        &spec(),
        "--trace",
        t,
        "--full",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(out.exists());
}

#[test]
fn a_duplicated_column_is_an_error_naming_it() {
    let dir = scratch("duplicate");
    let trace = dir.join("dup.csv");
    std::fs::write(&trace, "time,x,extra,x\n0,3,9,1\n1,1.5,9,1\n").unwrap();
    let t = trace.to_str().unwrap();
    let spec = spec();
    for follow in [false, true] {
        let mut args = vec!["monitor", spec.as_str(), "--trace", t];
        if follow {
            args.extend(["--follow", "--idle", "0.2 s"]);
        }
        let o = run(&args);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains("stlc::monitor::duplicate_column"), "{err}");
        assert!(
            err.contains(&format!(
                "the trace `{t}` has two columns `x` (columns 2 and 4)"
            )),
            "{err}"
        );
    }
}

#[test]
fn an_endless_line_on_standard_input_is_an_error_not_an_abort() {
    let mut child = stlc()
        .args(["monitor", &spec(), "--follow"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    // Two megabytes of NUL bytes, as `stlc monitor --follow < /dev/zero` would read; the
    // reader stops after the first megabyte, so the write may see a closed pipe.
    let _ = stdin.write_all(&vec![0u8; 2 << 20]);
    drop(stdin);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("line 1 of `standard input` is longer than 1048576 bytes"));
}

/// The values `--full` writes, by requirement and sample.
fn full_values(dir: &Path, trace: &Path) -> Vec<(String, usize, f64, bool)> {
    let out = dir.join("full.csv");
    let o = run(&[
        "monitor",
        &spec(),
        "--trace",
        trace.to_str().unwrap(),
        "--full",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.code().unwrap() <= 1, "{}", stderr(&o));
    let text = std::fs::read_to_string(out).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut values = Vec::new();
    for (k, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        for c in (1..header.len()).step_by(2) {
            let name = header[c].trim_end_matches(".robustness").to_owned();
            values.push((name, k, cells[c].parse().unwrap(), cells[c + 1] == "true"));
        }
    }
    values.sort_by(|a, b| (&a.0, a.1).cmp(&(&b.0, b.1)));
    values
}

#[test]
fn follow_in_a_pipeline_prints_what_the_offline_monitor_computes() {
    let dir = scratch("pipeline");
    let trace = dir.join("trace.csv");
    let mut text = String::from("time,x\n");
    for k in 0..40 {
        text.push_str(&format!("{k},{}\n", (k % 7) as f64 - 2.5));
    }
    std::fs::write(&trace, &text).unwrap();
    let o = stlc()
        .args(["monitor", &spec(), "--follow", "--format", "jsonl"])
        .stdin(std::fs::File::open(&trace).unwrap())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let mut online = Vec::new();
    let mut finals = Vec::new();
    let mut truncated = Vec::new();
    for line in String::from_utf8(o.stdout).unwrap().lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let name = v["spec"].as_str().unwrap().to_owned();
        let rob = match &v["robustness"] {
            serde_json::Value::String(s) if s == "inf" => f64::INFINITY,
            serde_json::Value::String(s) if s == "-inf" => f64::NEG_INFINITY,
            r => r.as_f64().unwrap(),
        };
        let sat = v["satisfied"].as_bool().unwrap();
        if v.get("final").is_some() {
            finals.push((name, sat, rob));
        } else {
            let sample = v["sample"].as_u64().unwrap() as usize;
            assert_eq!(v["time"].as_f64().unwrap(), sample as f64);
            if v.get("truncated").is_some() {
                assert_eq!(v["truncated"], serde_json::Value::Bool(true), "{line}");
                truncated.push((name.clone(), sample));
            }
            online.push((name, sample, rob, sat));
        }
    }
    online.sort_by(|a, b| (&a.0, a.1).cmp(&(&b.0, b.1)));
    assert_eq!(online, full_values(&dir, &trace));
    let names: Vec<&str> = finals.iter().map(|f| f.0.as_str()).collect();
    assert_eq!(names, ["safe", "reach", "later"]);
    // safe = always[0 s, 2 s] (x >= 1) on x = -2.5, -1.5, ...: violated by 3.5 at sample 0.
    assert_eq!(finals[0], ("safe".to_owned(), false, -3.5));
    // Marked as judged on cut windows: exactly the values whose reach passes sample 39 (`safe`
    // reads 2 samples ahead, `later` 20; `reach` reads to the end, which its windows end at).
    truncated.sort();
    let expected: Vec<(String, usize)> = (20..40)
        .map(|k| ("later".to_owned(), k))
        .chain((38..40).map(|k| ("safe".to_owned(), k)))
        .collect();
    assert_eq!(truncated, expected);
}

/// `stlc monitor --follow --idle IDLE` started on a trace file that holds one sample of a
/// past-only spec (`recent = once[0 s, 2 s] (x >= 1)`, x = 0 at t = 0): the child, the trace
/// to append to, and the child's stdout by lines.
fn follow_one_sample(
    test: &str,
    idle: &str,
) -> (
    std::process::Child,
    PathBuf,
    std::io::Lines<BufReader<std::process::ChildStdout>>,
) {
    let dir = scratch(test);
    let spec = dir.join("past.stl");
    std::fs::write(
        &spec,
        "period 1 s;\noutput x;\nspec recent = once[0 s, 2 s] (x >= 1);\n",
    )
    .unwrap();
    let trace = dir.join("trace.csv");
    std::fs::write(&trace, "time,x\n0,0\n").unwrap();
    let mut child = stlc()
        .args([
            "monitor",
            spec.to_str().unwrap(),
            "--follow",
            "--idle",
            idle,
        ])
        .arg("--trace")
        .arg(&trace)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let lines = BufReader::new(child.stdout.take().unwrap()).lines();
    (child, trace, lines)
}

#[test]
fn follow_a_growing_file_prints_verdicts_before_the_file_is_complete() {
    let (mut child, trace, mut lines) = follow_one_sample("tail", "1 s");
    // A past-only formula is decided at each sample, while the file is still growing.
    assert_eq!(lines.next().unwrap().unwrap(), "recent t=0 fails -1");
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&trace)
        .unwrap();
    file.write_all(b"1,2\n").unwrap();
    file.flush().unwrap();
    assert_eq!(lines.next().unwrap().unwrap(), "recent t=1 holds 1");
    file.write_all(b"2,0\n").unwrap();
    drop(file);
    let rest: Vec<String> = lines.map(Result::unwrap).collect();
    assert_eq!(rest, ["recent t=2 holds 1", "recent final fails -1"]);
    assert_eq!(child.wait().unwrap().code(), Some(1));
}

/// An idle time longer than the clock can count is waited out as forever is: the monitor
/// follows the file (its first verdict printed) instead of panicking on the conversion.
#[test]
fn an_idle_time_beyond_the_clock_follows_as_forever_does() {
    let (mut child, _, mut lines) = follow_one_sample("idle-forever", "1e308 s");
    assert_eq!(lines.next().unwrap().unwrap(), "recent t=0 fails -1");
    // Still following: it has not ended by itself.
    assert!(child.try_wait().unwrap().is_none());
    child.kill().unwrap();
    child.wait().unwrap();
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert!(!stderr.contains("panicked"), "{stderr}");
}
