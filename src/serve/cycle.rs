//! The loop: a [`Transport`] × an [`Mpc`] × a bound config → one [`CycleRecord`] per period,
//! appended to the trace and handed to an observer, and a [`ServeOutcome`] at the end.
//!
//! Each period, on a monotonic clock whose grid is fixed at the start (a late cycle does not
//! shift the next): read the measured signals and disturbances, check them (status, range,
//! staleness), call [`Mpc::plan`], write the inputs and publish the status, robustness and
//! verdicts, record the row. A fault (a bad, stale or out-of-range value, a lost connection,
//! a plan that fails) applies the safe input, restarts the controller's run, and is recorded;
//! the loop keeps going and reconnects with exponential backoff. A stop request ends the loop
//! after its current cycle (a cycle is bounded: the plan by its deadline, each request by the
//! transport's timeout): the safe input and the status `stopped` are written, the trace and
//! the session closed.

use std::time::{Duration, Instant};

use super::ServeError;
use super::bind::Bound;
use super::stop::{Stop, Stopped};
use super::trace::TraceWriter;
use super::transport::{Quality, Reading, Transport, Value, WriteStatus};
use crate::mpc::{Measurement, Mpc};

/// The loop's time: monotonic, counted from the clock's origin. The loop reads it for its grid,
/// its lags, its plan times and its backoff, and waits on it, so that a test can drive the loop
/// on a virtual clock (no wall-clock margins in assertions).
pub trait Clock {
    /// The time since the clock's origin.
    fn now(&mut self) -> Duration;
    /// Returns at `t` or later, or as soon as `stop` is requested; at once when `t` has
    /// passed or a stop was requested before.
    fn sleep_until(&mut self, t: Duration, stop: &Stop);
}

/// The wall clock: [`Instant`] since [`MonotonicClock::start`].
#[derive(Clone, Copy, Debug)]
pub struct MonotonicClock {
    origin: Instant,
}

impl MonotonicClock {
    /// A clock whose origin is now.
    pub fn start() -> Self {
        MonotonicClock {
            origin: Instant::now(),
        }
    }
}

impl Clock for MonotonicClock {
    fn now(&mut self) -> Duration {
        self.origin.elapsed()
    }

    fn sleep_until(&mut self, t: Duration, stop: &Stop) {
        let _ = stop.wait_until(self.origin + t);
    }
}

/// What went wrong in a cycle, if anything: the cause of a safe input.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// A value unchanged for `periods` periods.
    Stale {
        /// The signal.
        signal: String,
        /// Periods unchanged.
        periods: u32,
    },
    /// A value the server marked bad.
    BadStatus {
        /// The signal.
        signal: String,
        /// The status code.
        code: u32,
    },
    /// A value outside its declared range.
    OutOfRange {
        /// The signal.
        signal: String,
        /// The scaled value.
        value: f64,
    },
    /// A node whose value is not what the config declares (no value, or an array where a
    /// scalar is expected).
    Malformed {
        /// The signal.
        signal: String,
    },
    /// The connection is lost (or was never made); the loop is reconnecting.
    Connection {
        /// The transport's message.
        message: String,
    },
    /// The controller could not plan on the measurement.
    Controller {
        /// The controller's message.
        message: String,
    },
}

impl Fault {
    /// A short code for the trace (`stale`, `bad_status`, `out_of_range`, `malformed`,
    /// `connection`, `controller`).
    pub fn code(&self) -> &'static str {
        match self {
            Fault::Stale { .. } => "stale",
            Fault::BadStatus { .. } => "bad_status",
            Fault::OutOfRange { .. } => "out_of_range",
            Fault::Malformed { .. } => "malformed",
            Fault::Connection { .. } => "connection",
            Fault::Controller { .. } => "controller",
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Stale { signal, periods } => {
                write!(f, "stale {signal}: unchanged for {periods} periods")
            }
            Fault::BadStatus { signal, code } => write!(f, "bad_status {signal}: 0x{code:08X}"),
            Fault::OutOfRange { signal, value } => write!(f, "out_of_range {signal}: {value}"),
            Fault::Malformed { signal } => write!(f, "malformed {signal}"),
            Fault::Connection { message } => write!(f, "connection: {message}"),
            Fault::Controller { message } => write!(f, "controller: {message}"),
        }
    }
}

/// What happened to a cycle's writes.
#[derive(Clone, Debug, PartialEq)]
pub enum WriteOutcome {
    /// Every node took its value.
    Written,
    /// Some nodes refused theirs: `(node, status code)`.
    Refused(Vec<(String, u32)>),
    /// Nothing was sent (no connection), or the connection failed during the write.
    NotSent,
}

impl std::fmt::Display for WriteOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WriteOutcome::Written => f.write_str("ok"),
            WriteOutcome::NotSent => f.write_str("not_sent"),
            WriteOutcome::Refused(nodes) => {
                let parts: Vec<String> = nodes
                    .iter()
                    .map(|(n, c)| format!("refused {n} 0x{c:08X}"))
                    .collect();
                f.write_str(&parts.join(" "))
            }
        }
    }
}

/// One period of the loop, as the trace records it.
#[derive(Clone, Debug, PartialEq)]
pub struct CycleRecord {
    /// The cycle, from 0: its row's time is `cycle * h` (the spec's period).
    pub cycle: u64,
    /// The measured states (scaled), in the model's order; NaN where nothing was read.
    pub states: Vec<f64>,
    /// The inputs commanded (the plan's, or the safe input), in the spec's order.
    pub inputs: Vec<f64>,
    /// The disturbances' current values (the first of a forecast), in the controller's
    /// order; NaN where nothing was read.
    pub disturbances: Vec<f64>,
    /// The step's status label (`optimal`, ...), or `fault`.
    pub status: String,
    /// The wall time of `plan`, seconds (0 without a plan).
    pub plan_s: f64,
    /// The predicted robustness of the applied plan.
    pub predicted_robustness: Option<f64>,
    /// The cycle's fault.
    pub fault: Option<Fault>,
    /// What happened to the writes.
    pub write: WriteOutcome,
    /// How long after its grid time the cycle started, seconds.
    pub lag_s: f64,
    /// From the cycle's start to the end of its writes, seconds.
    pub cycle_s: f64,
    /// Whether the writes ended after the next grid time (the cycle missed its period).
    pub late: bool,
    /// Seconds since the loop's start (its grid time 0).
    pub wall_s: f64,
}

/// Receives every cycle's record as it is written (progress, a live display, a test).
pub trait CycleObserver {
    /// Called once per cycle, after the trace row is written.
    fn observe(&mut self, record: &CycleRecord);
}

impl CycleObserver for () {
    fn observe(&mut self, _record: &CycleRecord) {}
}

/// The run's totals.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ServeOutcome {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles whose writes ended after the next grid time.
    pub late: u64,
    /// Cycles with a fault.
    pub faults: u64,
    /// Cycles with a refused write.
    pub refused: u64,
    /// Every cycle's start lag behind its grid time, seconds.
    pub lags_s: Vec<f64>,
    /// Every cycle's duration, seconds.
    pub cycle_s: Vec<f64>,
    /// How the run ended when it was stopped before its periods were done (or, without
    /// `periods`, at all).
    pub stopped: Option<Stopped>,
}

/// The run: how many periods (`None`: until the process is stopped), the wall period, and
/// the spec's period (the trace's time step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopTiming {
    /// Periods to run.
    pub periods: Option<u64>,
    /// The wall-clock period.
    pub period: Duration,
    /// The spec's sampling period, seconds (the trace's `t` step).
    pub spec_period_s: f64,
    /// The first and the longest wait between reconnection attempts.
    pub backoff: (Duration, Duration),
}

/// The state of the connection between cycles.
struct Link {
    /// When the next connection attempt may start.
    next_attempt: Duration,
    /// The wait after the next failed attempt.
    backoff: Duration,
    /// The message of the last failure.
    last_error: Option<String>,
}

/// Per signal, the last raw values and how many periods they have not changed.
#[derive(Default)]
struct Staleness {
    last: Vec<Option<Vec<f64>>>,
    unchanged: Vec<u32>,
}

impl Staleness {
    /// Updates signal `i` with `values` and returns the periods it has been unchanged.
    fn update(&mut self, i: usize, values: &[f64]) -> u32 {
        if self.last.len() <= i {
            self.last.resize(i + 1, None);
            self.unchanged.resize(i + 1, 0);
        }
        let (Some(last), Some(count)) = (self.last.get_mut(i), self.unchanged.get_mut(i)) else {
            return 0;
        };
        // Bit equality: a live measurement changes in its last digits from one period to
        // the next; a frozen one repeats exactly.
        let same = last.as_deref().is_some_and(|l| {
            l.len() == values.len()
                && l.iter()
                    .zip(values)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
        });
        *count = if same { count.saturating_add(1) } else { 0 };
        *last = Some(values.to_vec());
        *count
    }
}

/// Runs the loop: `periods` cycles (or until `stop`) of read, plan, write, publish, record.
///
/// Errors: only what stops the run: a trace that cannot be written. Faults of the plant, a
/// lost connection and refused writes are recorded and the loop goes on.
#[expect(
    clippy::too_many_arguments,
    reason = "the loop's parts, each from its own owner; `serve_on` is the public entry"
)]
pub(crate) fn run_loop(
    mpc: &mut Mpc,
    transport: &mut dyn Transport,
    bound: &Bound,
    timing: LoopTiming,
    mut trace: TraceWriter,
    observer: &mut dyn CycleObserver,
    clock: &mut dyn Clock,
    stop: &Stop,
) -> Result<ServeOutcome, ServeError> {
    let horizon = mpc.settings().horizon;
    let start = clock.now();
    let mut outcome = ServeOutcome::default();
    let mut link = Link {
        next_attempt: start,
        backoff: timing.backoff.0,
        last_error: None,
    };
    let mut stale = Staleness::default();
    // The cycle at which the controller's current run started (its sample 0).
    let mut run_start: Option<u64> = None;
    let read_nodes: Vec<&str> = bound
        .states
        .iter()
        .chain(&bound.disturbances)
        .map(|s| s.node.as_str())
        .collect();
    let safe: Vec<f64> = bound.inputs.iter().map(|i| i.safe).collect();
    let mut cycle: u64 = 0;
    while timing.periods.is_none_or(|n| cycle < n) {
        let due = start
            + timing
                .period
                .saturating_mul(u32::try_from(cycle).unwrap_or(u32::MAX));
        clock.sleep_until(due, stop);
        // A stop asked for while waiting (or during the last cycle): no new cycle.
        if stop.requested().is_some() {
            break;
        }
        let began = clock.now();
        let lag_s = began.saturating_sub(due).as_secs_f64();
        let mut states = vec![f64::NAN; bound.states.len()];
        let mut disturbances = vec![f64::NAN; bound.disturbances.len()];
        let mut forecast: Vec<Vec<f64>> = Vec::new();
        let mut fault: Option<Fault> = None;

        if !transport.is_connected() {
            if began >= link.next_attempt {
                match transport.connect() {
                    Ok(()) => {
                        link.backoff = timing.backoff.0;
                        link.last_error = None;
                    }
                    Err(e) => {
                        link.next_attempt = clock.now() + link.backoff;
                        link.backoff = (link.backoff * 2).min(timing.backoff.1);
                        link.last_error = Some(e.message);
                    }
                }
            }
            if !transport.is_connected() {
                fault = Some(Fault::Connection {
                    message: link
                        .last_error
                        .clone()
                        .unwrap_or_else(|| "not connected; waiting to retry".to_owned()),
                });
            }
        }
        if fault.is_none() {
            match transport.read(&read_nodes) {
                Ok(readings) => {
                    fault = check_readings(
                        bound,
                        &readings,
                        &mut stale,
                        &mut states,
                        &mut disturbances,
                        &mut forecast,
                        horizon,
                    );
                }
                Err(e) => {
                    // Retry at the next cycle at once, then with backoff.
                    link.next_attempt = clock.now();
                    link.backoff = timing.backoff.0;
                    link.last_error = Some(e.message.clone());
                    fault = Some(Fault::Connection { message: e.message });
                }
            }
        }

        let mut status = "fault".to_owned();
        let mut plan_s = 0.0;
        let mut predicted_robustness = None;
        let mut verdicts: Vec<(usize, bool)> = Vec::new();
        let mut inputs = safe.clone();
        if fault.is_none() {
            let first = *run_start.get_or_insert(cycle);
            let k = u32::try_from(cycle - first).unwrap_or(u32::MAX);
            let measurement = Measurement {
                state: states.clone(),
                forecast,
            };
            let t0 = clock.now();
            match mpc.plan(k, &measurement) {
                Ok(decision) => {
                    plan_s = clock.now().saturating_sub(t0).as_secs_f64();
                    status = decision.status.label().to_owned();
                    predicted_robustness = decision.predicted_robustness;
                    verdicts = decision
                        .verdicts
                        .iter()
                        .map(|d| (d.requirement, d.satisfied))
                        .collect();
                    match decision.inputs() {
                        Some(u) => inputs = u,
                        // No plan (infeasible under `stop`, a solver limit): the safe input,
                        // and the controller's history says so.
                        None => {
                            if let Err(e) = mpc.set_applied(&safe) {
                                fault = Some(Fault::Controller {
                                    message: e.to_string(),
                                });
                            }
                        }
                    }
                }
                Err(e) => {
                    plan_s = clock.now().saturating_sub(t0).as_secs_f64();
                    fault = Some(Fault::Controller {
                        message: e.to_string(),
                    });
                }
            }
        }
        if fault.is_some() {
            // The history the controller judges has a gap: its next run starts afresh.
            if run_start.take().is_some() {
                mpc.reset();
            }
            inputs = safe.clone();
            status = "fault".to_owned();
        }

        let write = if transport.is_connected() {
            let mut values: Vec<(&str, Value)> = bound
                .inputs
                .iter()
                .zip(&inputs)
                .map(|(slot, &u)| {
                    (
                        slot.node.as_str(),
                        Value::Double(u * slot.scale + slot.offset),
                    )
                })
                .collect();
            if let Some(node) = &bound.status {
                values.push((node.as_str(), Value::Text(status.clone())));
            }
            if let Some(node) = &bound.fault {
                let text = fault.as_ref().map(ToString::to_string).unwrap_or_default();
                values.push((node.as_str(), Value::Text(text)));
            }
            if let (Some(node), Some(r)) = (&bound.robustness, predicted_robustness) {
                values.push((node.as_str(), Value::Double(r)));
            }
            for (requirement, satisfied) in &verdicts {
                if let Some(Some(node)) = bound.verdicts.get(*requirement) {
                    values.push((node.as_str(), Value::Bool(*satisfied)));
                }
            }
            match transport.write(&values) {
                Ok(statuses) => written(&values, &statuses),
                Err(e) => {
                    link.next_attempt = clock.now();
                    link.last_error = Some(e.message.clone());
                    if fault.is_none() {
                        fault = Some(Fault::Connection { message: e.message });
                    }
                    WriteOutcome::NotSent
                }
            }
        } else {
            WriteOutcome::NotSent
        };
        let ended = clock.now();
        let next_due = due + timing.period;
        let record = CycleRecord {
            cycle,
            states,
            inputs,
            disturbances,
            status,
            plan_s,
            predicted_robustness,
            late: ended > next_due,
            fault,
            write,
            lag_s,
            cycle_s: ended.saturating_sub(began).as_secs_f64(),
            wall_s: began.saturating_sub(start).as_secs_f64(),
        };
        trace.append(&record, timing.spec_period_s)?;
        outcome.cycles += 1;
        outcome.late += u64::from(record.late);
        outcome.faults += u64::from(record.fault.is_some());
        outcome.refused += u64::from(matches!(record.write, WriteOutcome::Refused(_)));
        outcome.lags_s.push(record.lag_s);
        outcome.cycle_s.push(record.cycle_s);
        observer.observe(&record);
        cycle += 1;
    }
    if let Some(cause) = stop.requested() {
        let safe_input = if bound.safe_on_stop {
            Some(write_stopped(transport, bound, &safe))
        } else {
            None
        };
        outcome.stopped = Some(Stopped {
            cause,
            cycles: cycle,
            safe_input,
        });
    }
    transport.disconnect();
    trace.close()?;
    Ok(outcome)
}

/// After a stop: the safe input and the status `stopped` (the fault node cleared), in one
/// write, when the session is open.
fn write_stopped(transport: &mut dyn Transport, bound: &Bound, safe: &[f64]) -> WriteOutcome {
    if !transport.is_connected() {
        return WriteOutcome::NotSent;
    }
    let mut values: Vec<(&str, Value)> = bound
        .inputs
        .iter()
        .zip(safe)
        .map(|(slot, &u)| {
            (
                slot.node.as_str(),
                Value::Double(u * slot.scale + slot.offset),
            )
        })
        .collect();
    if let Some(node) = &bound.fault {
        values.push((node.as_str(), Value::Text(String::new())));
    }
    if let Some(node) = &bound.status {
        values.push((node.as_str(), Value::Text(STOPPED_STATUS.to_owned())));
    }
    match transport.write(&values) {
        Ok(statuses) => written(&values, &statuses),
        Err(_) => WriteOutcome::NotSent,
    }
}

/// A write's outcome from the server's status per node.
fn written(values: &[(&str, Value)], statuses: &[WriteStatus]) -> WriteOutcome {
    let refused: Vec<(String, u32)> = values
        .iter()
        .zip(statuses)
        .filter_map(|((node, _), s)| match s {
            WriteStatus::Refused { code } => Some(((*node).to_owned(), *code)),
            WriteStatus::Accepted => None,
        })
        .collect();
    if refused.is_empty() {
        WriteOutcome::Written
    } else {
        WriteOutcome::Refused(refused)
    }
}

/// The status node's text after a stop.
pub(crate) const STOPPED_STATUS: &str = "stopped";

/// Scales and checks a cycle's readings into `states`, `disturbances` and the forecast;
/// returns the first fault.
fn check_readings(
    bound: &Bound,
    readings: &[Reading],
    stale: &mut Staleness,
    states: &mut [f64],
    disturbances: &mut [f64],
    forecast: &mut Vec<Vec<f64>>,
    horizon: usize,
) -> Option<Fault> {
    let mut fault = None;
    let slots = bound.states.iter().chain(&bound.disturbances);
    let n_states = bound.states.len();
    for (i, (slot, reading)) in slots.zip(readings).enumerate() {
        let is_state = i < n_states;
        let scaled: Vec<f64> = reading
            .values
            .iter()
            .map(|v| v * slot.scale + slot.offset)
            .collect();
        let first = scaled.first().copied().unwrap_or(f64::NAN);
        let target = if is_state {
            states.get_mut(i)
        } else {
            disturbances.get_mut(i - n_states)
        };
        if let Some(t) = target {
            *t = first;
        }
        let unchanged = stale.update(i, &reading.values);
        let this = if let Quality::Bad { code } = reading.quality {
            Some(Fault::BadStatus {
                signal: slot.name.clone(),
                code,
            })
        } else if scaled.is_empty()
            || scaled.iter().any(|v| !v.is_finite())
            || (is_state && scaled.len() != 1)
        {
            Some(Fault::Malformed {
                signal: slot.name.clone(),
            })
        } else if let Some(value) = slot
            .range
            .and_then(|[lo, hi]| scaled.iter().copied().find(|v| *v < lo || *v > hi))
        {
            Some(Fault::OutOfRange {
                signal: slot.name.clone(),
                value,
            })
        } else if slot.stale_after > 0 && unchanged >= slot.stale_after {
            Some(Fault::Stale {
                signal: slot.name.clone(),
                periods: unchanged,
            })
        } else {
            None
        };
        if fault.is_none() {
            fault = this;
        }
        if !is_state {
            forecast.push(forecast_of(&scaled, horizon));
        }
    }
    if readings.len() != n_states + bound.disturbances.len() && fault.is_none() {
        fault = Some(Fault::Connection {
            message: format!(
                "the server returned {} values for {} nodes",
                readings.len(),
                n_states + bound.disturbances.len()
            ),
        });
    }
    fault
}

/// A disturbance's forecast over `horizon` samples: a scalar held, an array taken as it is
/// (its last value held past its end, shortened to the horizon).
fn forecast_of(values: &[f64], horizon: usize) -> Vec<f64> {
    let last = values.last().copied().unwrap_or(f64::NAN);
    (0..horizon)
        .map(|i| values.get(i).copied().unwrap_or(last))
        .collect()
}
