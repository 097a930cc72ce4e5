//! `stlc solve` through the command-line layer: the files of `--out`, the exit codes, the
//! infeasible report, the binding diagnostic at the declaration, `--emit`, `--cost`.

use clap::Parser;
use stlc::cli::{Cli, CliError, Exit, run};

use crate::support::{render, root, temp_dir};

/// Runs `stlc <args>` in the repository root; stdout and the outcome.
fn stlc(args: &[&str]) -> (String, Result<Exit, CliError>) {
    std::env::set_current_dir(root()).unwrap();
    let cli = Cli::try_parse_from(std::iter::once("stlc").chain(args.iter().copied())).unwrap();
    let mut out = Vec::new();
    let result = run(&cli, &mut out);
    (String::from_utf8(out).unwrap(), result)
}

const REACH_AVOID: [&str; 5] = [
    "solve",
    "specs/stlpy/reach_avoid.stl",
    "--model",
    "models/double_integrator.toml",
    "--x0=1,2,0,0",
];

fn rendered_error(result: Result<Exit, CliError>) -> (u8, String) {
    let err = result.expect_err("the command fails");
    (err.exit_code, render(err.report.as_ref()))
}

#[test]
fn solve_writes_a_trajectory_the_monitor_confirms() {
    let dir = temp_dir("reach_avoid");
    let dir_arg = dir.display().to_string();
    let mut args = REACH_AVOID.to_vec();
    args.extend(["--out", &dir_arg]);
    let (stdout, result) = stlc(&args);
    assert!(matches!(result, Ok(Exit::Success)), "{stdout}");
    assert!(stdout.contains("status: optimal (horizon 10)"), "{stdout}");
    assert!(stdout.contains("rho: 0.500000"), "{stdout}");

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("solution.json")).unwrap()).unwrap();
    assert_eq!(json["status"], "optimal");
    assert_eq!(json["verified"], true);
    assert!((json["rho"].as_f64().unwrap() - 0.5).abs() < 1e-6);
    assert!(json["binaries"].as_u64().unwrap() > 0);
    assert!(json["rows"].as_u64().unwrap() > 0);
    assert!(json["build_s"].as_f64().unwrap() >= 0.0);

    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "time_s,ax,ay,px,py,vx,vy");
    assert_eq!(lines.len(), 1 + 11, "header and samples 0 ..= 10");
    assert!(dir.join("trajectory.svg").exists(), "the figure");

    // The written trajectory satisfies the spec for `stlc monitor` as well.
    let trace = dir.join("trajectory.csv").display().to_string();
    let (stdout, result) = stlc(&["monitor", "specs/stlpy/reach_avoid.stl", "--trace", &trace]);
    assert!(matches!(result, Ok(Exit::Success)), "{stdout}");
}

#[test]
fn infeasible_problem_is_reported_with_exit_code_1() {
    let dir = temp_dir("infeasible");
    let dir_arg = dir.display().to_string();
    let mut args = REACH_AVOID.to_vec();
    args.extend(["--param", "T=3", "--out", &dir_arg]);
    let (stdout, result) = stlc(&args);
    assert!(
        stdout.contains("status: infeasible (horizon 3)"),
        "{stdout}"
    );
    let (code, rendered) = rendered_error(result);
    assert_eq!(code, 1);
    insta::assert_snapshot!(rendered);
    let json = std::fs::read_to_string(dir.join("solution.json")).unwrap();
    assert!(json.contains("\"status\": \"infeasible\""), "{json}");
    assert!(!dir.join("trajectory.csv").exists());
}

#[test]
fn model_without_the_spec_names_is_a_diagnostic_at_the_declaration() {
    let (_, result) = stlc(&[
        "solve",
        "specs/stlpy/reach_avoid.stl",
        "--model",
        "tests/solve/fixtures/wrong_names.toml",
        "--x0=1,2,0,0",
    ]);
    let (code, rendered) = rendered_error(result);
    assert_eq!(code, 1);
    insta::assert_snapshot!(rendered);
}

#[test]
fn wrong_length_of_x0_is_an_error() {
    let (_, result) = stlc(&[
        "solve",
        "specs/stlpy/reach_avoid.stl",
        "--model",
        "models/double_integrator.toml",
        "--x0=1,2",
    ]);
    let (code, rendered) = rendered_error(result);
    assert_eq!(code, 1);
    assert!(rendered.contains("stlc::mpc::length"), "{rendered}");
}

#[test]
fn missing_model_file_exits_2() {
    let (_, result) = stlc(&[
        "solve",
        "specs/stlpy/reach_avoid.stl",
        "--model",
        "models/no_such_model.toml",
        "--x0=1,2,0,0",
    ]);
    assert_eq!(result.expect_err("fails").exit_code, 2);
}

#[test]
fn emit_lp_prints_the_whole_problem_without_solving() {
    let mut args = REACH_AVOID.to_vec();
    args.extend(["--param", "T=3", "--emit", "lp"]);
    let (stdout, result) = stlc(&args);
    assert!(matches!(result, Ok(Exit::Success)));
    assert!(stdout.starts_with("\\ specs/stlpy/reach_avoid.stl\nMaximize\n obj: rho\n"));
    // The dynamics are in it, one banded row per state and sample (the default formulation).
    assert!(
        stdout.contains("dyn.px_2: -px_1 - vx_1 + px_2 = 0"),
        "{stdout}"
    );
    assert!(
        stdout.contains("dyn.vx_2: -ax_1 - vx_1 + vx_2 = 0"),
        "{stdout}"
    );
    assert!(!stdout.contains("status:"));
}

#[test]
fn emit_lp_with_the_dense_formulation_has_the_defining_rows() {
    let mut args = REACH_AVOID.to_vec();
    args.extend(["--param", "T=3", "--emit", "lp", "--formulation", "dense"]);
    let (stdout, result) = stlc(&args);
    assert!(matches!(result, Ok(Exit::Success)));
    // The position after two steps as the dense expression in the first input.
    assert!(stdout.contains("px_2.def: -ax_0 + px_2 = 1"), "{stdout}");
    assert!(!stdout.contains("dyn."), "{stdout}");
}

fn cost_objective_solves_subject_to_the_spec(cost: &str) {
    let mut args = REACH_AVOID.to_vec();
    args.extend(["--cost", cost]);
    let (stdout, result) = stlc(&args);
    assert!(matches!(result, Ok(Exit::Success)), "{cost}: {stdout}");
    assert!(stdout.contains("objective: "), "{stdout}");
    // The optimum of a cost lies on a region's edge; the required margin keeps it inside.
    assert!(
        stdout.contains("monitor: reach_avoid satisfied (robustness 0.000010)"),
        "{stdout}"
    );
}

#[test]
fn l1_cost_solves_subject_to_the_spec() {
    cost_objective_solves_subject_to_the_spec("l1");
}

#[test]
#[ignore = "5-10 s (Clarabel branch and bound): cargo test --release --test solve -- --ignored quadratic"]
fn quadratic_cost_solves_subject_to_the_spec() {
    cost_objective_solves_subject_to_the_spec("quadratic");
}

/// Issue 22, item 5: the input at the last sample is decided by the MILP (it used to be
/// beyond the horizon, +inf, while the monitor held `u_{T-1}`): rho 0.1 is the optimum and
/// the monitor agrees. On main before: rho 5, monitor -0.9, `monitor_disagrees`.
#[test]
fn the_input_at_the_last_sample_is_a_decision() {
    let dir = temp_dir("input_at_end");
    let dir_arg = dir.display().to_string();
    let (stdout, result) = stlc(&[
        "solve",
        "tests/fixtures/user/input_at_end.stl",
        "--model",
        "tests/fixtures/user/hold.toml",
        "--x0",
        "0",
        "--horizon",
        "1",
        "--out",
        &dir_arg,
    ]);
    assert!(matches!(result, Ok(Exit::Success)), "{stdout}");
    assert!(stdout.contains("rho: 0.100000"), "{stdout}");
    assert!(
        stdout.contains("monitor: r satisfied (robustness 0.100000)"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let last: Vec<f64> = csv
        .lines()
        .nth(2)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(last[1] >= 0.9, "u_1 = {}", last[1]);
}

/// Issue 22, item 4: an empty window makes rho unbounded; that is a requirement that holds
/// vacuously (robustness +inf, as the monitor says), not a solver limit.
#[test]
fn an_empty_window_holds_vacuously() {
    let (stdout, result) = stlc(&[
        "solve",
        "tests/fixtures/user/empty_window.stl",
        "--model",
        "tests/fixtures/user/hold.toml",
        "--x0",
        "0",
        "--horizon",
        "2",
    ]);
    assert!(matches!(result, Ok(Exit::Success)), "{stdout}");
    assert!(stdout.contains("status: optimal"), "{stdout}");
    assert!(
        stdout.contains("rho: +inf (every requirement holds vacuously"),
        "{stdout}"
    );
    assert!(
        stdout.contains("monitor: r satisfied (robustness inf)"),
        "{stdout}"
    );
}

/// Issue 22, item 2: a horizon shorter than a requirement's window is refused at the
/// requirement (the MILP would take the missing samples as met and the monitor would judge a
/// clipped window).
#[test]
fn a_horizon_shorter_than_a_requirement_is_refused() {
    let (_, result) = stlc(&[
        "solve",
        "tests/fixtures/user/dwell.stl",
        "--model",
        "tests/fixtures/user/hold.toml",
        "--x0",
        "0",
        "--horizon",
        "5",
    ]);
    let (code, text) = rendered_error(result);
    assert_eq!(code, 1);
    assert!(text.contains("stlc::solve::horizon_too_short"), "{text}");
    assert!(
        text.contains("requirement `r` reads 30 samples ahead, past the trajectory of 5 samples"),
        "{text}"
    );
    assert!(text.contains("`--horizon 30`"), "{text}");
}

/// Issue 22, item 6: `--soft` finds the least-violating trajectory of an infeasible spec,
/// writes it, and exits 1 saying by how much it misses.
#[test]
fn soft_finds_the_least_violating_trajectory() {
    let dir = temp_dir("soft");
    let dir_arg = dir.display().to_string();
    let (stdout, result) = stlc(&[
        "solve",
        "tests/fixtures/user/dwell.stl",
        "--model",
        "tests/fixtures/user/hold.toml",
        "--x0",
        "0",
        "--soft",
        "--out",
        &dir_arg,
    ]);
    assert!(stdout.contains("rho: -3.000000"), "{stdout}");
    assert!(
        stdout.contains("monitor: r violated (robustness -3.000000)"),
        "{stdout}"
    );
    let (code, text) = rendered_error(result);
    assert_eq!(code, 1);
    assert!(text.contains("stlc::solve::violated"), "{text}");
    assert!(text.contains("misses `r` by 3"), "{text}");
    assert!(dir.join("trajectory.csv").exists());
    // Without `--soft` the same problem is infeasible.
    let (_, result) = stlc(&[
        "solve",
        "tests/fixtures/user/dwell.stl",
        "--model",
        "tests/fixtures/user/hold.toml",
        "--x0",
        "0",
    ]);
    let (_, text) = rendered_error(result);
    assert!(text.contains("stlc::solve::infeasible"), "{text}");
}

/// `stlc solve` takes `stlc mpc`'s cost syntax (`--track NAME=REF[:W]`, `--effort NAME=W`)
/// for the same terms as `--weight NAME=W[@REF]`.
#[test]
fn solve_takes_the_cost_syntax_of_mpc() {
    let run = |terms: &[&str]| {
        let mut args = REACH_AVOID.to_vec();
        args.extend(["--cost", "l1"]);
        args.extend_from_slice(terms);
        let (stdout, result) = stlc(&args);
        assert!(matches!(result, Ok(Exit::Success)), "{stdout}");
        stdout
            .lines()
            .find(|l| l.starts_with("objective:"))
            .unwrap()
            .to_owned()
    };
    assert_eq!(
        run(&[
            "--weight", "ax=1", "--weight", "ay=2", "--weight", "px=0.1@5"
        ]),
        run(&[
            "--effort", "ax=1", "--effort", "ay=2", "--track", "px=5:0.1"
        ])
    );
}
