//! Hostile and careless inputs to the front-end commands (the audit classes of the newcomer
//! issue): each gets the documented exit code and a message that names what is wrong.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use crate::common::stlc_binary as stlc;
use std::path::PathBuf;
use std::process::Output;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn tmp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlc-bad-inputs-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `check a.stl missing.stl b.stl` checks `a` and `b`, then exits 2 naming the missing file
/// with the OS reason.
#[test]
fn check_goes_on_past_a_missing_file() {
    let o = stlc(&[
        "check",
        "specs/warm_water.stl",
        "tests/fixtures/none.stl",
        "docs/tour.stl",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let out = stdout(&o);
    assert!(out.contains("specs/warm_water.stl: ok"), "{out}");
    assert!(out.contains("docs/tour.stl: ok"), "{out}");
    let err = stderr(&o);
    assert!(err.contains("cannot read 1 of 3 files"), "{err}");
    assert!(err.contains("tests/fixtures/none.stl"), "{err}");
    assert!(err.contains("No such file or directory"), "{err}");
}

/// With `--format json`, an unreadable file is a diagnostic in the JSON, and stdout is valid
/// JSON.
#[test]
fn check_json_reports_io_errors_as_json() {
    let dir = tmp_dir("json");
    let o = stlc(&[
        "check",
        "--format",
        "json",
        "tests/fixtures/none.stl",
        dir.to_str().unwrap(),
        "specs/warm_water.stl",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is JSON");
    let diags = v["diagnostics"].as_array().unwrap();
    let io: Vec<&serde_json::Value> = diags
        .iter()
        .filter(|d| d["code"] == "stlc::io::read_failed")
        .collect();
    assert_eq!(io.len(), 2, "{v}");
    assert_eq!(io[0]["file"], "tests/fixtures/none.stl");
    assert!(io[0]["message"].as_str().unwrap().contains("No such file"));
    assert!(
        io[1]["message"].as_str().unwrap().contains("directory"),
        "{}",
        io[1]["message"]
    );
}

/// A directory given as a spec exits 2 with the OS reason in every spec-reading command.
#[test]
fn directory_as_spec_exits_2() {
    let dir = tmp_dir("dir-spec");
    let d = dir.to_str().unwrap();
    for args in [
        vec!["check", d],
        vec!["fmt", d],
        vec!["compile", d, "--horizon", "3"],
        vec!["monitor", d, "--trace", "tests/fixtures/none.csv"],
    ] {
        let o = stlc(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("directory"), "{args:?}: {}", stderr(&o));
    }
}

/// Lints are allowed per run (`--allow`) and per declaration (`// stlc: allow(...)`); a
/// misspelt lint is refused with the nearest name, in both places.
#[test]
fn lints_can_be_allowed() {
    let dir = tmp_dir("allow");
    let spec = dir.join("s.stl");
    std::fs::write(
        &spec,
        "period 1 s;\ninput u : kW in [0, 10];\n\
         // stlc: allow(strict_inequality)\n\
         let a = u > 1 kW;\n\
         let b = u < 9 kW;\n\
         spec s = always[0 s, 3 s] (a && b);\n",
    )
    .unwrap();
    let s = spec.to_str().unwrap();
    let o = stlc(&["check", s]);
    assert_eq!(o.status.code(), Some(0));
    let out = stdout(&o);
    // `a` is allowed by its directive; `b` still warns.
    assert!(out.contains("ok, 1 spec, 1 warning"), "{out}");
    assert!(out.contains("u < 9 kW"), "{out}");
    assert!(!out.contains("u > 1 kW\n    ·"), "{out}");

    let o = stlc(&["check", "--allow", "strict_inequality", s]);
    assert!(
        stdout(&o).contains("ok, 1 spec, 0 warnings"),
        "{}",
        stdout(&o)
    );
    let o = stlc(&["check", "--allow", "stlc::lint::strict_inequality", s]);
    assert!(stdout(&o).contains("0 warnings"), "{}", stdout(&o));

    let o = stlc(&["check", "--allow", "strict_inequalty", s]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("did you mean `strict_inequality`"),
        "{}",
        stderr(&o)
    );

    std::fs::write(
        &spec,
        "period 1 s;\ninput u : kW in [0, 10];\n\
         let a = u > 1 kW; // stlc: allow(strict_inequalty)\n\
         spec s = always[0 s, 3 s] a;\n",
    )
    .unwrap();
    let o = stlc(&["check", s]);
    assert_eq!(o.status.code(), Some(1));
    let out = stdout(&o);
    assert!(out.contains("stlc::check::unknown_lint"), "{out}");
    assert!(out.contains("did you mean `strict_inequality`"), "{out}");
}

/// The shipped spec is quiet: its one intended strict inequality is allowed in the file.
#[test]
fn shipped_spec_has_no_warnings() {
    let o = stlc(&["check", "specs/warm_water.stl"]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(
        stdout(&o),
        "specs/warm_water.stl: ok, 2 specs, 0 warnings\n"
    );
    assert_eq!(stderr(&o), "");
}

/// One rule for every time flag: a time takes a unit, as in a spec; a bare number (which
/// elsewhere counts samples) is refused with the fix.
#[test]
fn time_flags_need_a_unit() {
    for args in [
        vec!["check", "specs/warm_water.stl", "--end", "1200"],
        vec![
            "compile",
            "specs/warm_water.stl",
            "--horizon",
            "3",
            "--end",
            "1200",
        ],
        vec!["simulate", "--duration", "1200"],
        vec!["simulate", "--period", "60"],
    ] {
        let o = stlc(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(
            stderr(&o).contains("has no unit; write `") && stderr(&o).contains(" s` for seconds"),
            "{args:?}: {}",
            stderr(&o)
        );
    }
    let o = stlc(&["check", "specs/warm_water.stl", "--end", "20 min"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// The default `compile` listing of a 3000-term disjunction: the provenance of each row names
/// the right line (it is found by binary search in a line index now, which made the listing
/// linear; it used to scan from the start of the file per row).
#[test]
fn large_disjunction_lists() {
    let dir = tmp_dir("listing");
    let spec = dir.join("wide.stl");
    // Bands, so that no disjunct is trivially true and the disjunction is really encoded.
    let terms: Vec<String> = (0..3000)
        .map(|i| format!("(x >= {i} && x <= {i}.5)"))
        .collect();
    std::fs::write(
        &spec,
        format!(
            "period 1 s;\noutput x in [0, 4000];\nspec wide = always[0 s, 2 s] (\n  {}\n);\n",
            terms.join("\n  || ")
        ),
    )
    .unwrap();
    let o = stlc(&["compile", spec.to_str().unwrap(), "--horizon", "2"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    // Provenance names the line of each disjunct: disjunct i is on line 4 + i.
    assert!(
        out.contains("subformula `x >= 2998 && x <= 2998.5` (line 3002), sample 2"),
        "missing a late disjunct's line"
    );
}

/// Control bytes in a spec (an escape sequence in a comment, a bell, a lone carriage return)
/// and in a trace cell never reach the terminal raw: a report shows their control pictures
/// (`␛`) in snippets and escapes (`\u{1b}`) in messages.
#[test]
fn control_bytes_are_never_printed_raw() {
    let dir = tmp_dir("control");
    let spec = dir.join("esc.stl");
    std::fs::write(
        &spec,
        "period 1 s;\ninput x in [0, 1];\n// \x1b[2J\x1b]0;pwned\x07 \r\nspec a = always[0 s, 2 s] (xx >= 0);\n",
    )
    .unwrap();
    for args in [
        vec!["check", spec.to_str().unwrap()],
        vec!["check", spec.to_str().unwrap(), "--color", "always"],
    ] {
        let o = stlc(&args);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        let shown = format!("{}{}", stdout(&o), stderr(&o));
        assert!(shown.contains("unknown"), "{shown}");
        assert!(
            shown.contains("\u{241b}[2J\u{241b}]0;pwned\u{2407}"),
            "{shown}"
        );
        assert!(
            !shown.contains("\x07") && !shown.contains("[2J\x1b"),
            "{shown:?}"
        );
    }

    let good = dir.join("good.stl");
    std::fs::write(
        &good,
        "period 1 s;\ninput x in [0, 1];\nspec a = always[0 s, 2 s] (x >= 0);\n",
    )
    .unwrap();
    let trace = dir.join("esc.csv");
    std::fs::write(&trace, "time,x\n0,0.5\n1,\x1b[31mred\n").unwrap();
    let o = stlc(&[
        "monitor",
        good.to_str().unwrap(),
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("\\u{1b}[31mred"), "{err}");
    assert!(!err.contains('\x1b'), "{err:?}");
}

/// A name of a million characters (a generated or corrupted file) is refused by the parser
/// with its length, and no message echoes it whole: the report stays a few lines long.
#[test]
fn a_megabyte_name_is_refused_without_echoing_it() {
    let dir = tmp_dir("long-name");
    let spec = dir.join("long.stl");
    let name = "a".repeat(1_000_000);
    std::fs::write(
        &spec,
        format!("period 1 s;\noutput y in [0, 10];\nspec r = always[0 s, 2 s] ({name} >= 1);\n"),
    )
    .unwrap();
    let o = stlc(&["check", spec.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let shown = format!("{}{}", stdout(&o), stderr(&o));
    assert!(shown.contains("stlc::syntax::name_too_long"), "{shown}");
    assert!(shown.contains("a name of 1000000 bytes"), "{shown}");
    assert!(shown.len() < 4_000, "{} bytes of output", shown.len());
}
