//! `stlc monitor --follow`: samples read as they arrive (standard input, or a file being
//! appended to), each requirement's value printed as soon as it is decided.

use std::io::{BufRead, Read, Write};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::files::open_trace;
use super::report::{JsonNumber, exact, human};
use super::{Args, Format, Io, predicate_error, short_trace_warnings};
use crate::cli::{CliError, Exit};
use crate::monitor::{Decided, MonitorOptions, Online, TraceReader};

/// How often a followed file is polled for new data. Samples of a plant come every second
/// or slower; a tenth of a second keeps the delay small at no measurable cost.
const POLL_INTERVAL: Duration = Duration::from_millis(100);

/// A file read like `tail -f`: at its end, wait for more data until `idle` has passed
/// without any (forever when `idle` is `None`), and only then report the end.
struct Tail {
    file: std::fs::File,
    idle: Option<Duration>,
}

impl Read for Tail {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let start = Instant::now();
        loop {
            let n = self.file.read(buf)?;
            if n > 0 || buf.is_empty() {
                return Ok(n);
            }
            if self.idle.is_some_and(|idle| start.elapsed() >= idle) {
                return Ok(0);
            }
            std::thread::sleep(POLL_INTERVAL);
        }
    }
}

/// `stlc monitor --follow`: samples in as they arrive, one line per decided value out.
pub(super) fn follow(
    args: &Args,
    loaded: &crate::cli::spec_file::LoadedSpec,
    selected: &[usize],
    opts: &MonitorOptions,
    out: &mut dyn Write,
) -> Result<Exit, CliError> {
    let spec = &loaded.spec;
    let mut online = Online::new(spec, selected, opts).map_err(CliError::input)?;
    let (input, path): (Box<dyn BufRead>, String) = match &args.trace {
        Some(p) => {
            let file = open_trace(p)?;
            // An idle time longer than the clock can count (about 5.8e11 years) is waited
            // out as forever is.
            let idle = args.idle.and_then(|s| Duration::try_from_secs_f64(s).ok());
            (
                Box::new(std::io::BufReader::new(Tail { file, idle })),
                p.display().to_string(),
            )
        }
        None => (
            Box::new(std::io::stdin().lock()),
            "standard input".to_owned(),
        ),
    };
    let signals = online.signals().to_vec();
    let mut reader = TraceReader::new(input, &path, spec, &signals).map_err(CliError::input)?;
    let io = |source| {
        CliError::usage(Io {
            path: "standard output".to_owned(),
            action: "write",
            source,
        })
    };
    let mut row = vec![0.0; signals.len()];
    let mut decided: Vec<Decided> = Vec::new();
    let mut first: Vec<Option<Decided>> = vec![None; online.requirements().len()];
    let mut printer = Printer {
        format: args.format,
        period: spec.period_s,
        t0: 0.0,
    };
    while reader
        .next_row(&mut row)
        .map_err(CliError::input)?
        .is_some()
    {
        printer.t0 = reader.first_time().unwrap_or(0.0);
        decided.clear();
        online
            .push_into(&row, &mut decided)
            .map_err(|e| predicate_error(e, loaded))?;
        printer
            .decided(out, &online, &decided, &mut first)
            .map_err(io)?;
    }
    let len = online.samples();
    let rest = online.finish().map_err(CliError::input)?;
    printer
        .decided(out, &online, &rest, &mut first)
        .map_err(io)?;

    short_trace_warnings(spec, selected, len, loaded);
    let mut all_hold = true;
    for (name, verdict) in online.requirements().iter().zip(&first) {
        let (satisfied, robustness) =
            verdict.map_or((false, f64::NEG_INFINITY), |d| (d.satisfied, d.robustness));
        all_hold &= satisfied;
        printer.last(out, name, satisfied, robustness).map_err(io)?;
    }
    Ok(if all_hold {
        Exit::Success
    } else {
        Exit::Failure
    })
}

/// Writes `--follow` lines, each flushed at once so that a pipeline sees it.
struct Printer {
    format: Format,
    period: f64,
    /// Time of the first row.
    t0: f64,
}

#[derive(Serialize)]
struct JsonDecided<'a> {
    spec: &'a str,
    sample: u64,
    time: f64,
    satisfied: bool,
    robustness: JsonNumber,
    /// Present (`true`) only on a value judged on windows cut by the end of the input.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    truncated: bool,
}

#[derive(Serialize)]
struct JsonFinal<'a> {
    spec: &'a str,
    #[serde(rename = "final")]
    last: bool,
    satisfied: bool,
    robustness: JsonNumber,
}

impl Printer {
    fn decided(
        &self,
        out: &mut dyn Write,
        online: &Online,
        decided: &[Decided],
        first: &mut [Option<Decided>],
    ) -> std::io::Result<()> {
        for d in decided {
            if let Some(slot @ None) = first.get_mut(d.requirement) {
                *slot = Some(*d);
            }
            let name = online
                .requirements()
                .get(d.requirement)
                .map_or("", String::as_str);
            // u64 -> f64 is exact below 2^53 samples.
            let time = self.t0 + d.sample as f64 * self.period;
            match self.format {
                Format::Text => writeln!(
                    out,
                    "{name} t={} {} {}{}",
                    exact(time),
                    holds(d.satisfied),
                    human(d.robustness),
                    if d.truncated { " truncated" } else { "" }
                )?,
                Format::Json | Format::Jsonl => {
                    serde_json::to_writer(
                        &mut *out,
                        &JsonDecided {
                            spec: name,
                            sample: d.sample,
                            time,
                            satisfied: d.satisfied,
                            robustness: d.robustness.into(),
                            truncated: d.truncated,
                        },
                    )?;
                    writeln!(out)?;
                }
            }
            out.flush()?;
        }
        Ok(())
    }

    fn last(
        &self,
        out: &mut dyn Write,
        name: &str,
        satisfied: bool,
        robustness: f64,
    ) -> std::io::Result<()> {
        match self.format {
            Format::Text => writeln!(
                out,
                "{name} final {} {}",
                holds(satisfied),
                human(robustness)
            )?,
            Format::Json | Format::Jsonl => write_final_jsonl(out, name, satisfied, robustness)?,
        }
        out.flush()
    }
}

fn holds(satisfied: bool) -> &'static str {
    if satisfied { "holds" } else { "fails" }
}

pub(super) fn write_final_jsonl(
    out: &mut dyn Write,
    name: &str,
    satisfied: bool,
    robustness: f64,
) -> std::io::Result<()> {
    serde_json::to_writer(
        &mut *out,
        &JsonFinal {
            spec: name,
            last: true,
            satisfied,
            robustness: robustness.into(),
        },
    )?;
    writeln!(out)
}
