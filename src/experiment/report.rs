//! Run outputs: [`ClosedLoopTrace`] → `trace.csv` (or `signals.csv` for an open-ended run),
//! [`Summary`] → `summary.json` and a short human summary for stdout.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Serialize, Serializer};

use super::config::ExperimentConfig;
use super::error::ExperimentError;
use super::trace::{ClosedLoopTrace, Distribution, distribution};
use crate::mpc::StepStatus;

/// Plant-side verdict of one requirement, from the monitor on the sampled plant trace.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SpecVerdict {
    /// Requirement name (`phi1`).
    pub name: String,
    /// Satisfied at sample 0.
    pub satisfied: bool,
    /// Robustness at sample 0 (may be infinite; written as `"inf"` / `"-inf"` in JSON).
    #[serde(serialize_with = "finite_or_string")]
    pub robustness: f64,
}

/// Why the loop ended, for the summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TerminationReport {
    /// All samples up to `end` were controlled.
    HorizonReached,
    /// The MILP of `step` was infeasible (policy `stop`).
    Infeasible {
        /// Closed-loop step.
        step: usize,
        /// What could not be met (spec names and the first absolute sample in question).
        explanation: String,
    },
    /// The solver hit its limit at `step`.
    SolverLimit {
        /// Closed-loop step.
        step: usize,
        /// Which limit, in words (`time limit`, `iteration limit`), when known.
        #[serde(skip_serializing_if = "Option::is_none")]
        limit: Option<String>,
    },
}

/// Timing of a run, seconds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Timing {
    /// Build + solve per MILP step.
    pub per_step: Option<Distribution>,
    /// Build (lift, encode, cost rows) per step.
    pub build: Option<Distribution>,
    /// HiGHS per step (all cut rounds).
    pub solve: Option<Distribution>,
    /// MILP solves per step.
    pub solves_per_step: Option<Distribution>,
    /// The whole closed loop including the plant, seconds.
    pub loop_total_s: f64,
}

/// Everything `summary.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// The spec file.
    pub spec: String,
    /// The predictor used (`koopman (fitted in-process, K = 10000, seed 0)`, a file, ...).
    pub predictor: String,
    /// The spec's parameters with the values the run used, `--param` overrides marked.
    pub params: Vec<ParamReport>,
    /// The settings of the run.
    pub settings: ExperimentConfig,
    /// Why the loop ended.
    pub termination: TerminationReport,
    /// Per-spec satisfaction and robustness on the plant trace.
    pub plant_verdicts: Vec<SpecVerdict>,
    /// Smallest output between samples (integrator) over the whole run, output unit. It
    /// includes the initial transient; the human summary prints it only when no sample is
    /// constrained (see [`Summary::y_min_between_constrained`]).
    pub y_min_between: Option<f64>,
    /// Smallest sampled output at or after the first constrained sample, if any.
    pub y_min_constrained: Option<f64>,
    /// Smallest output between samples (integrator) over the periods that start at or after the
    /// first constrained sample, if any.
    pub y_min_between_constrained: Option<f64>,
    /// Energy used, input-unit hours (kWh).
    pub energy: f64,
    /// Steps whose MILP was infeasible (with `soften`: softened steps).
    pub infeasible_steps: Vec<usize>,
    /// Steps whose input was a fallback of the deadline, in order (empty without one).
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub fallback_steps: Vec<FallbackStep>,
    /// Steps whose `plan` took longer than the sampling period, in order (empty when every
    /// step was in time).
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub overrun_steps: Vec<usize>,
    /// Timing of the run.
    pub timing: Timing,
}

/// One `param` of the spec, as the run used it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParamReport {
    /// The parameter's name.
    pub name: String,
    /// Its value, in `unit`.
    pub value: f64,
    /// The unit of the value (`s` for times), if any.
    pub unit: Option<String>,
    /// Whether the value came from `--param` rather than the spec's declaration.
    pub overridden: bool,
}

impl Summary {
    /// Whether the run reached the end and every spec held on the plant (softened steps
    /// allowed: what counts is what the plant did).
    pub fn all_satisfied(&self) -> bool {
        self.plant_verdicts.iter().all(|v| v.satisfied)
            && self.termination == TerminationReport::HorizonReached
    }
}

/// A step whose deadline came before its problem was solved.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FallbackStep {
    /// The sample.
    pub step: usize,
    /// What was applied: `incumbent`, `shifted_plan` or `safe_input`.
    pub applied: &'static str,
    /// The incumbent's relative gap (`incumbent` only).
    pub gap: Option<f64>,
    /// The spec's robustness on the applied plan's predicted trajectory.
    pub predicted_robustness: Option<f64>,
}

/// Timing of a trace.
pub fn timing_of(trace: &ClosedLoopTrace, loop_total_s: f64) -> Timing {
    let solved: Vec<_> = trace
        .steps
        .iter()
        .filter(|s| s.status != StepStatus::Planned)
        .collect();
    let build: Vec<f64> = solved.iter().map(|s| s.build_s).collect();
    let solve: Vec<f64> = solved.iter().map(|s| s.solve_s).collect();
    let solves: Vec<f64> = solved.iter().map(|s| s.solves as f64).collect();
    Timing {
        per_step: distribution(&trace.step_times()),
        build: distribution(&build),
        solve: distribution(&solve),
        solves_per_step: distribution(&solves),
        loop_total_s,
    }
}

fn finite_or_string<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() {
        s.serialize_f64(*v)
    } else if *v > 0.0 {
        s.serialize_str("inf")
    } else if *v < 0.0 {
        s.serialize_str("-inf")
    } else {
        s.serialize_str("nan")
    }
}

fn csv_error(path: &Path, source: csv::Error) -> ExperimentError {
    ExperimentError::Csv {
        path: path.display().to_string(),
        source,
    }
}

fn io_error(path: &Path, source: std::io::Error) -> ExperimentError {
    ExperimentError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The CSV column of signal `name` of role `role` (`x`, `y`, `u`, `w`): its name, or
/// `role:name` when the plant uses the name for more than one role (a state measured as an
/// output of the same name).
fn column_names(trace: &ClosedLoopTrace) -> [Vec<String>; 4] {
    let groups = [
        ("x", &trace.state_names),
        ("y", &trace.output_names),
        ("u", &trace.input_names),
        ("w", &trace.disturbance_names),
    ];
    groups.map(|(role, names)| {
        names
            .iter()
            .map(|n| {
                let shared = groups.iter().filter(|(_, other)| other.contains(n)).count() > 1;
                if shared {
                    format!("{role}:{n}")
                } else {
                    n.clone()
                }
            })
            .collect()
    })
}

/// Writes `trace.csv`: `t`, the states, outputs, inputs and disturbances by name, then
/// `status, objective, build_ms, solve_ms, rows, binaries, solves`, the minimum of every output
/// between samples (`<output>_min_between`), `predicted_robustness` and `overrun` (1 when the
/// step's `plan` took longer than the sampling period, else 0). For the paper's plant:
/// `t, x1..x6, y, u, w, status, .., y_min_between, predicted_robustness`.
pub fn write_trace_csv(path: &Path, trace: &ClosedLoopTrace) -> Result<(), ExperimentError> {
    let mut w = csv::Writer::from_path(path).map_err(|e| csv_error(path, e))?;
    let [states, outputs, inputs, disturbances] = column_names(trace);
    let mut header: Vec<String> = vec!["t".to_owned()];
    header.extend(states);
    header.extend(outputs);
    header.extend(inputs);
    header.extend(disturbances);
    header.extend(
        [
            "status",
            "objective",
            "build_ms",
            "solve_ms",
            "rows",
            "binaries",
            "solves",
        ]
        .iter()
        .map(|s| (*s).to_owned()),
    );
    // The suffix says whose it is: the output's bare name.
    header.extend(
        trace
            .output_names
            .iter()
            .map(|y| format!("{y}_min_between")),
    );
    header.push("predicted_robustness".to_owned());
    header.push("overrun".to_owned());
    w.write_record(&header).map_err(|e| csv_error(path, e))?;
    let opt = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
    let all = |v: &[f64]| v.iter().map(|x| format!("{x}")).collect::<Vec<_>>();
    for (s, inputs) in trace.steps.iter().zip(held_inputs(trace)) {
        let mut row: Vec<String> = vec![format!("{}", s.t_s)];
        row.extend(all(&s.x));
        row.extend(all(&s.y));
        row.extend(all(&inputs));
        row.extend(all(&s.w));
        row.push(s.status.label().to_owned());
        row.push(opt(s.objective));
        row.push(format!("{:.4}", s.build_s * 1e3));
        row.push(format!("{:.4}", s.solve_s * 1e3));
        row.push(s.rows.to_string());
        row.push(s.binaries.to_string());
        row.push(s.solves.to_string());
        row.extend(
            (0..trace.output_names.len())
                .map(|j| opt(s.y_min_between.as_ref().and_then(|m| m.get(j).copied()))),
        );
        row.push(opt(s.predicted_robustness));
        row.push(u8::from(s.overrun.is_some()).to_string());
        w.write_record(&row).map_err(|e| csv_error(path, e))?;
    }
    w.flush().map_err(|e| io_error(path, e))
}

/// Writes `signals.csv`, the signals of an open-ended run: `t`, the states (`x:NAME`), outputs
/// (`y:NAME`), inputs and disturbances, `status`, the wall time of `plan` (`plan_ms`) and the
/// part of it in the solver (`solve_ms`: the step times `scripts/peers.sh` compares, read from
/// a run that records no problems). The final sample applies no input: its inputs are NaN, its
/// status `end`.
pub fn write_signals_csv(path: &Path, trace: &ClosedLoopTrace) -> Result<(), ExperimentError> {
    let mut text = String::from("t");
    for n in trace
        .state_names
        .iter()
        .map(|n| format!("x:{n}"))
        .chain(trace.output_names.iter().map(|n| format!("y:{n}")))
        .chain(trace.input_names.iter().cloned())
        .chain(trace.disturbance_names.iter().cloned())
    {
        let _ = write!(text, ",{n}");
    }
    text.push_str(",status,plan_ms,solve_ms\n");
    let inputs = held_inputs(trace);
    for (s, inputs) in trace.steps.iter().zip(&inputs) {
        let planned = s.status == StepStatus::Planned;
        let _ = write!(text, "{}", s.t_s);
        for v in s.x.iter().chain(&s.y).chain(inputs).chain(&s.w) {
            let _ = write!(text, ",{v}");
        }
        if planned {
            text.push_str(",end,,\n");
        } else {
            let _ = writeln!(
                text,
                ",{},{:.4},{:.4}",
                s.status.label(),
                s.plan_s * 1e3,
                s.solve_s * 1e3
            );
        }
    }
    std::fs::write(path, text).map_err(|e| io_error(path, e))
}

/// The inputs of every sample as the monitor reads them ([`super::verify::monitor_trace`]):
/// a sample that applies nothing (the final one of an open-ended run) holds the last input
/// applied before it, so that the file is a trace `stlc monitor` reads as the run was judged.
fn held_inputs(trace: &ClosedLoopTrace) -> Vec<Vec<f64>> {
    let mut last = vec![0.0; trace.input_names.len()];
    trace
        .steps
        .iter()
        .map(|s| {
            for (held, &u) in last.iter_mut().zip(&s.u) {
                if u.is_finite() {
                    *held = u;
                }
            }
            last.clone()
        })
        .collect()
}

/// Writes `summary.json` (pretty-printed).
pub fn write_summary_json(path: &Path, summary: &Summary) -> Result<(), ExperimentError> {
    let text = serde_json::to_string_pretty(summary).map_err(|source| ExperimentError::Json {
        path: path.display().to_string(),
        source,
    })?;
    std::fs::write(path, text + "\n").map_err(|e| io_error(path, e))
}

fn fmt_rob(v: f64) -> String {
    if v.is_finite() {
        format!("{v:+.3}")
    } else if v > 0.0 {
        "+inf".to_owned()
    } else {
        "-inf".to_owned()
    }
}

/// The short human summary printed by `stlc mpc`.
pub fn render_summary(summary: &Summary, label: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{label}: {} with {}", summary.spec, summary.predictor);
    let term = match &summary.termination {
        TerminationReport::HorizonReached => "reached the end".to_owned(),
        TerminationReport::Infeasible { step, explanation } => {
            format!("stopped: step {step} infeasible ({explanation})")
        }
        TerminationReport::SolverLimit { step, limit } => match limit {
            Some(limit) => format!("stopped: solver limit ({limit}) at step {step}"),
            None => format!("stopped: solver limit at step {step}"),
        },
    };
    let _ = writeln!(s, "  closed loop: {term}");
    for v in &summary.plant_verdicts {
        let _ = writeln!(
            s,
            "  {:<6} {:<9} robustness {}",
            v.name,
            if v.satisfied { "satisfied" } else { "VIOLATED" },
            fmt_rob(v.robustness)
        );
    }
    if let Some(m) = summary.y_min_constrained {
        let _ = writeln!(s, "  min sampled y where phi-constrained: {m:.4}");
    }
    // The whole-run minimum is the initial transient's (15 degC for the paper's x0): next to
    // the window-restricted minimum it says nothing, so it is printed only when no sample is
    // constrained. `summary.json` keeps both.
    match (summary.y_min_between_constrained, summary.y_min_between) {
        (Some(m), _) => {
            let _ = writeln!(
                s,
                "  min y between samples where phi-constrained (integrator): {m:.4}"
            );
        }
        (None, Some(m)) => {
            let _ = writeln!(
                s,
                "  min y between samples over the whole run (integrator): {m:.3}"
            );
        }
        (None, None) => {}
    }
    let _ = writeln!(s, "  energy: {:.2} kWh", summary.energy);
    if !summary.infeasible_steps.is_empty() {
        let _ = writeln!(
            s,
            "  infeasible (softened) steps: {:?}",
            summary.infeasible_steps
        );
    }
    if !summary.fallback_steps.is_empty() {
        let _ = writeln!(
            s,
            "  deadline fallbacks: {}",
            fallback_line(&summary.fallback_steps)
        );
    }
    if !summary.overrun_steps.is_empty() {
        let _ = writeln!(
            s,
            "  warning: steps that took longer than the sampling period: {:?}",
            summary.overrun_steps
        );
    }
    if let Some(d) = summary.timing.per_step {
        let _ = writeln!(
            s,
            "  per step (build+solve): median {:.2} ms, p95 {:.2} ms, max {:.2} ms; loop {:.1} ms",
            d.median * 1e3,
            d.p95 * 1e3,
            d.max * 1e3,
            summary.timing.loop_total_s * 1e3
        );
    }
    s
}

/// `incumbent at [3, 4], safe_input at [0]`: the steps of each kind of fallback.
fn fallback_line(steps: &[FallbackStep]) -> String {
    let mut parts = Vec::new();
    for kind in ["incumbent", "shifted_plan", "safe_input"] {
        let at: Vec<usize> = steps
            .iter()
            .filter(|f| f.applied == kind)
            .map(|f| f.step)
            .collect();
        if !at.is_empty() {
            parts.push(format!("{kind} at {at:?}"));
        }
    }
    parts.join(", ")
}

/// The detailed `--timing` report.
pub fn render_timing(t: &Timing) -> String {
    let mut s = String::new();
    let line = |s: &mut String, name: &str, d: &Option<Distribution>, scale: f64, unit: &str| {
        if let Some(d) = d {
            let _ = writeln!(
                s,
                "  {name:<16} median {:>8.3} {unit}  p95 {:>8.3} {unit}  max {:>8.3} {unit}  total {:>8.3} {unit}  (n = {})",
                d.median * scale,
                d.p95 * scale,
                d.max * scale,
                d.total * scale,
                d.count
            );
        }
    };
    let _ = writeln!(s, "timing:");
    line(&mut s, "build+solve", &t.per_step, 1e3, "ms");
    line(&mut s, "build", &t.build, 1e3, "ms");
    line(&mut s, "solve", &t.solve, 1e3, "ms");
    line(&mut s, "solves/step", &t.solves_per_step, 1.0, "  ");
    let _ = writeln!(
        s,
        "  closed loop (incl. plant): {:.3} ms",
        t.loop_total_s * 1e3
    );
    s
}
