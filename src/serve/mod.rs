//! `stlc serve`: the controller on a real plant. A [`ServeConfig`] (nodes, security, timing,
//! faults) × an [`Mpc`] × a [`Transport`] → [`serve`]: one cycle per period on a monotonic
//! clock (read, plan, write, publish), a trace row per cycle in the format `stlc monitor`
//! reads, and a [`ServeOutcome`] with the run's timing.
//!
//! A [`Stop`] (the CLI's Ctrl-C and SIGTERM, or a caller's request) ends the run after its
//! current cycle: the safe input is written (unless `[stop] write_safe = false`), the trace
//! closed and the session closed, and [`ServeOutcome::stopped`] says so.
//!
//! The loop is transport-agnostic: the OPC UA client (module `opcua`, behind the feature of
//! that name) is one [`Transport`]; the tests drive the loop with a fake plant. [`Mpc`] knows
//! nothing of either.

mod bind;
pub mod config;
mod cycle;
mod error;
#[cfg(feature = "opcua")]
pub mod opcua;
mod stop;
mod trace;
pub mod transport;

#[cfg(test)]
mod tests;

use std::path::PathBuf;
use std::time::Duration;

pub use bind::loop_settings;
pub use config::ServeConfig;
pub use cycle::{
    Clock, CycleObserver, CycleRecord, Fault, LoopTiming, MonotonicClock, ServeOutcome,
    WriteOutcome,
};
pub use error::ServeError;
pub use stop::{Stop, StopCause, Stopped};
pub use transport::{Quality, Reading, Transport, TransportError, Value, WriteStatus};

use crate::Mpc;

/// How a run goes: its length, its trace file, whether security mode `None` is allowed, and
/// the stop request it obeys.
#[derive(Clone, Debug, PartialEq)]
pub struct ServeOptions {
    /// Periods to run (`None`: until the process is stopped).
    pub periods: Option<u64>,
    /// The trace file (created, then one row appended and flushed per cycle).
    pub trace: PathBuf,
    /// Accept security mode `None` (`--insecure`).
    pub insecure: bool,
    /// The run ends after its current cycle once this is requested (a clone of it is kept
    /// by whoever may ask: a signal listener, another thread).
    pub stop: Stop,
}

/// Runs `mpc` against the plant behind `transport`, as `config` (read from `config_path`)
/// maps it. Build `mpc` with [`loop_settings`] so that its deadline leaves time for the write.
///
/// Errors: the config does not fit the controller (a signal without a node, a node for no
/// signal, a unit that differs), security mode `None` without `insecure`, or the trace cannot
/// be written. A fault of the plant, a lost connection or a refused write is recorded in the
/// trace and the run goes on. A stop request ([`ServeOptions::stop`]) is not an error: the
/// outcome's `stopped` says how the run ended.
pub fn serve(
    mpc: &mut Mpc,
    config: &ServeConfig,
    config_path: &str,
    transport: &mut dyn Transport,
    options: &ServeOptions,
    observer: &mut dyn CycleObserver,
) -> Result<ServeOutcome, ServeError> {
    let mut clock = MonotonicClock::start();
    serve_on(
        mpc,
        config,
        config_path,
        transport,
        options,
        observer,
        &mut clock,
    )
}

/// [`serve`] on a given [`Clock`] (the tests' virtual one; [`serve`] takes the monotonic
/// wall clock).
pub fn serve_on(
    mpc: &mut Mpc,
    config: &ServeConfig,
    config_path: &str,
    transport: &mut dyn Transport,
    options: &ServeOptions,
    observer: &mut dyn CycleObserver,
    clock: &mut dyn Clock,
) -> Result<ServeOutcome, ServeError> {
    let bound = bind::bind(config, mpc, config_path, options.insecure)?;
    let spec_period_s = mpc.spec().period_s;
    // The config's own period is checked with the config; the spec's is checked here, as
    // the one the loop would take.
    let period = Duration::try_from_secs_f64(config.period_s(spec_period_s)).map_err(|_| {
        ServeError::Invalid {
            path: config_path.to_owned(),
            key: "timing.period_s".into(),
            reason: format!(
                "must be given: the spec's period ({spec_period_s} s) is too long for the \
                 loop's clock"
            ),
        }
    })?;
    let timing = LoopTiming {
        periods: options.periods,
        period,
        spec_period_s,
        backoff: (
            Duration::from_secs_f64(config.faults.backoff_initial_s),
            Duration::from_secs_f64(config.faults.backoff_max_s),
        ),
    };
    let trace = trace::TraceWriter::create(&options.trace, &bound)?;
    cycle::run_loop(
        mpc,
        transport,
        &bound,
        timing,
        trace,
        observer,
        clock,
        &options.stop,
    )
}

/// The `q`-quantile (0 to 1) of `values` by the nearest rank, `None` when empty.
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    // Nearest rank: the smallest value with at least q n values at or below it.
    let rank = (q.clamp(0.0, 1.0) * n as f64).ceil() as usize;
    sorted.get(rank.clamp(1, n) - 1).copied()
}
