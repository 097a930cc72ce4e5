//! The loop over a fake plant on a virtual clock: timing (a late cycle does not shift the
//! next), faults (stale, bad status, out of range, lost connection, refused write),
//! recovery, and a stop (during a cycle, while waiting, without a connection). The clock advances only when the loop waits or the fake plant is slow, so no
//! assertion depends on how loaded the machine is.

use std::cell::{Cell, RefCell};
use std::collections::VecDeque;
use std::rc::Rc;
use std::time::Duration;

use super::*;
use crate::mpc::CostSettings;
use crate::{CheckOptions, LinearModel, MpcSettings};

const SPEC: &str = "period 60 s;
     input q : kW in [0, 5];
     output t : degC in [0, 40];
     disturbance t_out : degC;
     spec comfort = always[0 s, 10 min] (t >= 20 degC);";

const MODEL: &str = r#"schema = "stlc.model"
    version = 1
    period_s = 60.0
    inputs = [{ name = "q", unit = "kW" }]
    states = [{ name = "t", unit = "degC" }]
    disturbances = [{ name = "t_out", unit = "degC" }]
    a = [[0.9]]
    b = [[0.5]]
    e = [[0.1]]"#;

/// The loop's period on the virtual clock: the spec's, so that the plan's own deadline (a
/// share of it, on the wall clock) is never what a test meets.
const PERIOD_S: f64 = 60.0;

/// A clock that moves only when told: by the loop's waits, and by a slow read of the fake
/// plant (which shares its time). A stop can be scheduled at a time: a wait past it ends
/// there, with the stop requested (a signal while the loop waits).
#[derive(Clone, Default)]
struct VirtualClock {
    now: Rc<Cell<Duration>>,
    stop_at: Rc<RefCell<Option<(Duration, Stop)>>>,
}

impl VirtualClock {
    fn advance(&self, by: Duration) {
        self.now.set(self.now.get() + by);
    }
}

impl Clock for VirtualClock {
    fn now(&mut self) -> Duration {
        self.now.get()
    }

    fn sleep_until(&mut self, t: Duration, stop: &Stop) {
        if stop.requested().is_some() {
            return;
        }
        let scheduled = self.stop_at.borrow_mut().take_if(|(at, _)| *at < t);
        if let Some((at, s)) = scheduled {
            self.now.set(self.now.get().max(at));
            s.request(StopCause::Terminate);
            return;
        }
        if t > self.now.get() {
            self.now.set(t);
        }
    }
}

fn config(extra: &str) -> ServeConfig {
    let text = format!(
        r#"[server]
        endpoint = "opc.tcp://127.0.0.1:4840/"
        [security]
        mode = "None"
        policy = "None"
        [timing]
        period_s = {PERIOD_S}
        [faults]
        backoff_initial_s = 0.01
        backoff_max_s = 0.04
        [measure.t]
        node = "ns=2;s=t"
        unit = "degC"
        range = [0, 40]
        [disturbance.t_out]
        node = "ns=2;s=t_out"
        [input.q]
        node = "ns=2;s=q"
        safe = 1.5
        [publish]
        status = "ns=2;s=status"
        fault = "ns=2;s=fault"
        robustness = "ns=2;s=rho"
        verdicts = {{ comfort = "ns=2;s=v_comfort" }}
        {extra}"#
    );
    ServeConfig::from_toml(&text, "plant.toml").unwrap()
}

fn controller(config: &ServeConfig) -> Mpc {
    let spec = crate::check_str("room.stl", SPEC, &CheckOptions::default()).unwrap();
    let model = LinearModel::from_toml(MODEL, "room.toml").unwrap();
    let settings = MpcSettings {
        horizon: 10,
        cost: CostSettings::quadratic(&[("t", 1.0, 21.0)], &[("q", 0.1)]),
        ..MpcSettings::default()
    };
    Mpc::new(
        &spec,
        &model,
        loop_settings(config, spec.period_s, settings),
    )
    .unwrap()
}

/// What the fake plant does at a given read (by its count from 0).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Script {
    /// The model's own step.
    Normal,
    /// The same state as the last read (frozen).
    Frozen,
    /// A bad status on the state.
    Bad,
    /// A value outside the range.
    OutOfRange,
    /// The connection drops (the read fails; connects fail while the drop lasts).
    Drop,
    /// The read takes this long first.
    Slow(f64),
}

/// The room itself behind a fake session: `t+ = 0.9 t + 0.5 q + 0.1 t_out`, stepped at every
/// read after the first from the last written input.
struct FakePlant {
    t: f64,
    q: f64,
    connected: bool,
    script: VecDeque<Script>,
    reads: usize,
    refuse: Option<String>,
    writes: Vec<Vec<(String, Value)>>,
    connects: usize,
    down_for: usize,
    /// The loop's clock, which a slow read moves on.
    clock: VirtualClock,
    /// A stop asked for during this read (by its count from 0): a signal in mid-cycle.
    stop_on_read: Option<(usize, Stop)>,
}

impl FakePlant {
    fn new(script: Vec<Script>) -> Self {
        FakePlant {
            t: 21.0,
            q: 0.0,
            connected: false,
            script: script.into(),
            reads: 0,
            refuse: None,
            writes: Vec::new(),
            connects: 0,
            down_for: 0,
            clock: VirtualClock::default(),
            stop_on_read: None,
        }
    }

    fn inputs(&self) -> Vec<f64> {
        self.writes
            .iter()
            .map(|w| {
                w.iter()
                    .find_map(|(n, v)| match (n.as_str(), v) {
                        ("ns=2;s=q", Value::Double(x)) => Some(*x),
                        _ => None,
                    })
                    .unwrap_or(f64::NAN)
            })
            .collect()
    }
}

impl Transport for FakePlant {
    fn connect(&mut self) -> Result<(), TransportError> {
        self.connects += 1;
        if self.down_for > 0 {
            self.down_for -= 1;
            return Err(TransportError::new("connection refused"));
        }
        self.connected = true;
        Ok(())
    }

    fn is_connected(&self) -> bool {
        self.connected
    }

    fn read(&mut self, nodes: &[&str]) -> Result<Vec<Reading>, TransportError> {
        assert_eq!(nodes, ["ns=2;s=t", "ns=2;s=t_out"]);
        if let Some((at, stop)) = &self.stop_on_read
            && *at == self.reads
        {
            stop.request(StopCause::Interrupt);
        }
        let step = self.script.pop_front().unwrap_or(Script::Normal);
        let frozen = step == Script::Frozen;
        if self.reads > 0 && !frozen {
            self.t = 0.9 * self.t + 0.5 * self.q + 0.1 * 5.0;
        }
        self.reads += 1;
        let t = match step {
            Script::Drop => {
                self.connected = false;
                self.down_for = 2;
                return Err(TransportError::new("connection reset"));
            }
            Script::Slow(s) => {
                self.clock.advance(Duration::from_secs_f64(s));
                Reading::good(self.t)
            }
            Script::Bad => Reading {
                values: vec![self.t],
                quality: Quality::Bad { code: 0x8000_0000 },
            },
            Script::OutOfRange => Reading::good(99.0),
            Script::Normal | Script::Frozen => Reading::good(self.t),
        };
        Ok(vec![t, Reading::good(5.0)])
    }

    fn write(&mut self, values: &[(&str, Value)]) -> Result<Vec<WriteStatus>, TransportError> {
        self.writes.push(
            values
                .iter()
                .map(|(n, v)| ((*n).to_owned(), v.clone()))
                .collect(),
        );
        Ok(values
            .iter()
            .map(|(n, v)| {
                if let ("ns=2;s=q", Value::Double(q)) = (*n, v) {
                    self.q = *q;
                }
                if self.refuse.as_deref() == Some(*n) {
                    WriteStatus::Refused { code: 0x803B_0000 }
                } else {
                    WriteStatus::Accepted
                }
            })
            .collect())
    }

    fn disconnect(&mut self) {
        self.connected = false;
    }
}

struct Rows(Vec<CycleRecord>);

impl CycleObserver for Rows {
    fn observe(&mut self, record: &CycleRecord) {
        self.0.push(record.clone());
    }
}

fn run(
    plant: &mut FakePlant,
    periods: u64,
    extra: &str,
) -> (ServeOutcome, Vec<CycleRecord>, String) {
    run_until(plant, Some(periods), extra, Stop::new())
}

/// [`run`] for `periods` (`None`: until `stop`).
fn run_until(
    plant: &mut FakePlant,
    periods: Option<u64>,
    extra: &str,
    stop: Stop,
) -> (ServeOutcome, Vec<CycleRecord>, String) {
    let config = config(extra);
    let mut mpc = controller(&config);
    let dir = std::env::temp_dir().join(format!(
        "stlc-serve-{}-{}",
        std::process::id(),
        std::thread::current()
            .name()
            .unwrap_or("t")
            .replace("::", "-")
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let trace = dir.join("trace.csv");
    let options = ServeOptions {
        periods,
        trace: trace.clone(),
        insecure: true,
        stop,
    };
    let mut rows = Rows(Vec::new());
    let mut clock = plant.clock.clone();
    let outcome = serve_on(
        &mut mpc,
        &config,
        "plant.toml",
        plant,
        &options,
        &mut rows,
        &mut clock,
    )
    .unwrap();
    let text = std::fs::read_to_string(&trace).unwrap();
    (outcome, rows.0, text)
}

#[test]
fn a_clean_run_plans_every_cycle_and_writes_the_monitor_trace() {
    let mut plant = FakePlant::new(vec![]);
    // The requirement looks 10 samples ahead: its first verdict is decided at cycle 11.
    let (outcome, rows, text) = run(&mut plant, 13, "");
    assert_eq!(outcome.cycles, 13);
    assert_eq!(outcome.faults, 0);
    assert!(rows.iter().all(|r| r.status == "optimal"), "{rows:?}");
    assert!(rows.iter().all(|r| r.write == WriteOutcome::Written));
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,t,q,t_out,status,plan_ms,predicted_robustness,fault,write,lag_ms,cycle_ms,late,wall_s"
    );
    assert_eq!(text.lines().count(), 14);
    assert!(text.lines().nth(2).unwrap().starts_with("60,"));
    // The plant got the planned inputs, and reached comfort.
    assert_eq!(
        plant.inputs(),
        rows.iter().map(|r| r.inputs[0]).collect::<Vec<_>>()
    );
    assert!(plant.t >= 20.0 - 1e-6, "{}", plant.t);
    // The status and verdict nodes were published.
    let last = plant.writes.last().unwrap();
    assert!(last.contains(&("ns=2;s=status".to_owned(), Value::Text("optimal".into()))));
    assert!(last.iter().any(|(n, _)| n == "ns=2;s=rho"));
    assert!(
        plant
            .writes
            .iter()
            .flatten()
            .any(|(n, _)| n == "ns=2;s=v_comfort")
    );
}

#[test]
fn a_late_cycle_is_recorded_and_the_next_is_not_shifted() {
    // Cycle 2's read takes one and a half periods.
    let script = vec![
        Script::Normal,
        Script::Normal,
        Script::Slow(1.5 * PERIOD_S),
        Script::Normal,
        Script::Normal,
    ];
    let mut plant = FakePlant::new(script);
    let (outcome, rows, _) = run(&mut plant, 6, "");
    assert!(rows[2].late, "{:?}", rows[2]);
    assert_eq!(outcome.late, 1);
    // Cycle 3 starts at once, half a period behind its grid time; cycle 4 is back on the grid.
    assert!(!rows[3].late && !rows[4].late);
    assert_eq!(rows[3].lag_s, 0.5 * PERIOD_S, "{:?}", rows[3]);
    assert_eq!(rows[4].lag_s, 0.0, "{:?}", rows[4]);
    assert_eq!(rows[4].wall_s, 4.0 * PERIOD_S, "{:?}", rows[4]);
}

#[test]
fn frozen_measurements_are_stale_after_three_periods_and_the_loop_resumes() {
    let mut script = vec![Script::Normal; 2];
    script.extend([Script::Frozen; 4]);
    let mut plant = FakePlant::new(script);
    let (_, rows, text) = run(&mut plant, 10, "");
    let faults: Vec<Option<&str>> = rows
        .iter()
        .map(|r| r.fault.as_ref().map(Fault::code))
        .collect();
    // Reads 2..=5 repeat read 1: unchanged for 1, 2, 3, 4 periods.
    assert_eq!(faults[..4], [None, None, None, None]);
    assert_eq!(faults[4], Some("stale"));
    assert_eq!(faults[5], Some("stale"));
    assert_eq!(faults[6..], [None, None, None, None]);
    assert!(rows[4].inputs == vec![1.5] && rows[4].status == "fault");
    assert_eq!(rows[6].status, "optimal");
    assert!(text.contains("stale t: unchanged for 3 periods"), "{text}");
    // The fault node said so, and was cleared once the values moved again.
    let fault_at = |i: usize| {
        plant.writes[i]
            .iter()
            .find(|(n, _)| n == "ns=2;s=fault")
            .map(|(_, v)| v.clone())
    };
    assert_eq!(
        fault_at(4),
        Some(Value::Text("stale t: unchanged for 3 periods".into()))
    );
    assert_eq!(fault_at(7), Some(Value::Text(String::new())));
}

#[test]
fn bad_status_and_out_of_range_apply_the_safe_input() {
    let script = vec![
        Script::Normal,
        Script::Bad,
        Script::Normal,
        Script::OutOfRange,
    ];
    let mut plant = FakePlant::new(script);
    let (outcome, rows, _) = run(&mut plant, 6, "");
    assert_eq!(rows[1].fault.as_ref().map(Fault::code), Some("bad_status"));
    assert_eq!(
        rows[3].fault.as_ref().map(Fault::code),
        Some("out_of_range")
    );
    assert_eq!(outcome.faults, 2);
    assert_eq!(plant.inputs()[1], 1.5);
    assert_eq!(plant.inputs()[3], 1.5);
    assert_eq!(rows[5].status, "optimal");
}

#[test]
fn a_lost_connection_is_retried_with_backoff_and_the_loop_resumes() {
    let script = vec![Script::Normal, Script::Normal, Script::Drop];
    let mut plant = FakePlant::new(script);
    let (_, rows, _) = run(&mut plant, 12, "");
    assert_eq!(rows[2].fault.as_ref().map(Fault::code), Some("connection"));
    assert_eq!(rows[2].write, WriteOutcome::NotSent);
    // Two refused attempts (the plant is down), then a connection: planning again.
    assert!(plant.connects >= 4, "{}", plant.connects);
    assert!(rows.last().unwrap().status == "optimal", "{rows:?}");
    assert!(rows.iter().filter(|r| r.fault.is_some()).count() >= 3);
}

#[test]
fn a_refused_write_is_an_error_in_the_trace_not_a_crash() {
    let mut plant = FakePlant::new(vec![]);
    plant.refuse = Some("ns=2;s=q".to_owned());
    let (outcome, rows, text) = run(&mut plant, 4, "");
    assert_eq!(outcome.refused, 4);
    assert_eq!(
        rows[0].write,
        WriteOutcome::Refused(vec![("ns=2;s=q".to_owned(), 0x803B_0000)])
    );
    assert!(text.contains("refused ns=2;s=q 0x803B0000"), "{text}");
}

#[test]
fn mode_none_needs_the_insecure_flag_and_the_config_must_fit_the_controller() {
    let config = config("");
    let mpc = controller(&config);
    let e = bind::bind(&config, &mpc, "plant.toml", false).unwrap_err();
    assert!(matches!(e, ServeError::Insecure { .. }), "{e}");
    let mut other = config.clone();
    other.measure.clear();
    let e = bind::bind(&other, &mpc, "plant.toml", true).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the state `t` of the controller has no node in `plant.toml`"
    );
    let mut other = config.clone();
    if let Some(n) = other.measure.get_mut("t") {
        n.unit = Some("K".into());
    }
    let e = bind::bind(&other, &mpc, "plant.toml", true).unwrap_err();
    assert!(e.to_string().contains("`measure.t.unit`"), "{e}");
}

#[test]
fn the_deadline_leaves_the_write_reserve() {
    let config = config("");
    let s = loop_settings(&config, 60.0, MpcSettings::default());
    let budget = PERIOD_S * (1.0 - config::DEFAULT_WRITE_RESERVE_SHARE);
    assert_eq!(s.deadline, Some(crate::mpc::Deadline::Seconds(budget)));
    assert_eq!(s.step_time_budget_s, Some(budget));
    assert!(s.monitor);
}

/// The writes of the fake plant after its first `n`: (node, value) lists.
fn writes_after(plant: &FakePlant, n: usize) -> &[Vec<(String, Value)>] {
    plant.writes.get(n..).unwrap_or_default()
}

#[test]
fn a_stop_in_mid_cycle_finishes_it_then_writes_the_safe_input_and_closes() {
    let stop = Stop::new();
    let mut plant = FakePlant::new(vec![]);
    // SIGINT arrives during cycle 3's read; the run has no length of its own.
    plant.stop_on_read = Some((3, stop.clone()));
    let (outcome, rows, text) = run_until(&mut plant, None, "", stop);
    // Cycle 3 ran to its end (planned and written), and no cycle after it.
    assert_eq!(outcome.cycles, 4);
    assert!(
        rows.iter()
            .all(|r| r.status == "optimal" && r.fault.is_none())
    );
    assert_eq!(text.lines().count(), 5, "{text}");
    assert!(text.ends_with('\n'));
    assert_eq!(
        outcome.stopped,
        Some(Stopped {
            cause: StopCause::Interrupt,
            cycles: 4,
            safe_input: Some(WriteOutcome::Written),
        })
    );
    // One more write after the cycles': the safe input, the fault cleared, `stopped`.
    let after = writes_after(&plant, 4);
    assert_eq!(
        after,
        [vec![
            ("ns=2;s=q".to_owned(), Value::Double(1.5)),
            ("ns=2;s=fault".to_owned(), Value::Text(String::new())),
            ("ns=2;s=status".to_owned(), Value::Text("stopped".into())),
        ]]
    );
    assert_eq!(plant.q, 1.5);
    assert!(!plant.connected, "the session is closed");
}

#[test]
fn a_stop_while_waiting_starts_no_new_cycle() {
    let stop = Stop::new();
    let mut plant = FakePlant::new(vec![]);
    // SIGTERM half-way between cycle 2's grid time and cycle 3's.
    let at = Duration::from_secs_f64(2.5 * PERIOD_S);
    *plant.clock.stop_at.borrow_mut() = Some((at, stop.clone()));
    let (outcome, rows, _) = run_until(&mut plant, Some(10), "", stop);
    assert_eq!(outcome.cycles, 3);
    assert_eq!(rows.len(), 3);
    let stopped = outcome.stopped.unwrap();
    assert_eq!(stopped.cause, StopCause::Terminate);
    assert_eq!(stopped.safe_input, Some(WriteOutcome::Written));
    // The wait ended at the signal, not at the next grid time.
    assert_eq!(plant.clock.now.get(), at);
    assert_eq!(plant.inputs().last(), Some(&1.5));
}

#[test]
fn a_stop_without_write_safe_leaves_the_last_input() {
    let stop = Stop::new();
    let mut plant = FakePlant::new(vec![]);
    plant.stop_on_read = Some((2, stop.clone()));
    let (outcome, rows, _) = run_until(&mut plant, None, "[stop]\nwrite_safe = false", stop);
    assert_eq!(outcome.cycles, 3);
    assert_eq!(outcome.stopped.unwrap().safe_input, None);
    // Only the cycles' writes: the plant keeps the last planned input.
    assert_eq!(plant.writes.len(), 3);
    assert_eq!(plant.q, rows[2].inputs[0]);
    assert!(!plant.connected);
}

#[test]
fn a_stop_without_a_connection_cannot_write_the_safe_input() {
    let stop = Stop::new();
    let mut plant = FakePlant::new(vec![]);
    plant.down_for = 100;
    *plant.clock.stop_at.borrow_mut() =
        Some((Duration::from_secs_f64(1.5 * PERIOD_S), stop.clone()));
    let (outcome, rows, _) = run_until(&mut plant, None, "", stop);
    assert_eq!(outcome.cycles, 2);
    assert!(rows.iter().all(|r| r.write == WriteOutcome::NotSent));
    assert_eq!(
        outcome.stopped.unwrap().safe_input,
        Some(WriteOutcome::NotSent)
    );
    assert!(plant.writes.is_empty());
}

#[test]
fn the_stop_table_is_checked() {
    let e = ServeConfig::from_toml(
        "[server]\nendpoint = \"opc.tcp://h:1/\"\n[stop]\nwrite_saef = true\n",
        "plant.toml",
    )
    .unwrap_err();
    assert!(e.to_string().contains("unknown field `write_saef`"), "{e}");
    assert!(config("").stop.write_safe);
}

#[test]
fn quantiles_by_nearest_rank() {
    let v = [3.0, 1.0, 2.0, 4.0];
    assert_eq!(quantile(&v, 0.5), Some(2.0));
    assert_eq!(quantile(&v, 0.99), Some(4.0));
    assert_eq!(quantile(&v, 0.0), Some(1.0));
    assert_eq!(quantile(&[], 0.5), None);
}
