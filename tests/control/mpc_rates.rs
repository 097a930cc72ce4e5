//! Rate terms and rate limits on inputs (`CostSettings::rates`, do-mpc's `rterm`, and
//! `MpcSettings::rate_limits`): a rate weight smooths the applied input with the spec still
//! met on the plant, and a rate limit bounds every move, the first one against the input
//! applied before.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use stlc::monitor::{self, Trace};
use stlc::mpc::{CostSettings, InputCost, MpcError, RateLimit};
use stlc::{CheckOptions, LinearModel, Measurement, Mpc, MpcSettings};

/// A room that must reach 21 degC within 5 min and hold it, a heater that is not allowed to
/// run at more than 4.5 kW for two minutes in a row (binaries in every step).
const ROOM: &str = "period 60 s;
input q : kW in [0, 5];
output t : degC in [0, 40];
disturbance t_out : degC;
spec warm = always[5 min, 20 min] (t >= 20.5 degC);
spec duty = always[0 s, 20 min] (historically[0 s, 1 min] (q >= 4.5 kW) -> q <= 3 kW);";

const MODEL: &str = r#"schema = "stlc.model"
version = 1
period_s = 60.0
inputs = [{ name = "q", unit = "kW" }]
states = [{ name = "t", unit = "degC" }]
disturbances = [{ name = "t_out", unit = "degC" }]
a = [[0.9]]
b = [[0.5]]
e = [[0.1]]"#;

/// The outside temperature: a cold snap between samples 8 and 12, so the input must move.
fn t_out(k: u32) -> f64 {
    if (8..12).contains(&k) { 0.0 } else { 5.0 }
}

/// Runs the closed loop on the model itself for 21 samples: applied inputs, and the
/// monitor's verdicts on the plant trace.
fn run(settings: MpcSettings) -> (Vec<f64>, Vec<monitor::Verdict>) {
    let spec = stlc::check_str("room.stl", ROOM, &CheckOptions::default()).unwrap();
    let model = LinearModel::from_toml(MODEL, "room.toml").unwrap();
    let mut mpc = Mpc::new(&spec, &model, settings).unwrap();
    let (mut t, mut ts, mut qs, mut ws) = (16.0_f64, vec![], vec![], vec![]);
    for k in 0..21 {
        let forecast = vec![(k..k + 8).map(t_out).collect()];
        let d = mpc
            .plan(
                k,
                &Measurement {
                    state: vec![t],
                    forecast,
                },
            )
            .unwrap();
        assert!(d.is_feasible(), "sample {k}: {:?}", d.status);
        let q = d.inputs().unwrap()[0];
        ts.push(t);
        qs.push(q);
        ws.push(t_out(k));
        t = 0.9 * t + 0.5 * q + 0.1 * t_out(k);
    }
    let id = |name: &str| spec.signal_by_name(name).unwrap();
    let trace = Trace::new([(id("t"), ts), (id("q"), qs.clone()), (id("t_out"), ws)]).unwrap();
    (qs, monitor::evaluate(&spec, &trace).unwrap())
}

fn settings(rate: f64, limit: Option<f64>) -> MpcSettings {
    let mut cost = CostSettings::quadratic(&[("t", 1.0, 21.0)], &[("q", 0.01)]);
    cost.rates = vec![InputCost {
        input: "q".into(),
        weight: rate,
    }];
    MpcSettings {
        horizon: 8,
        // A run of 21 samples: each requirement is enforced at sample 0 with the history, as
        // the monitor judges it (open-ended, a window past the horizon would count as met).
        end_s: Some(21.0 * 60.0),
        cost,
        rate_limits: limit
            .map(|max| RateLimit {
                input: "q".into(),
                max,
            })
            .into_iter()
            .collect(),
        ..MpcSettings::default()
    }
}

fn total_variation(u: &[f64]) -> f64 {
    u.windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

#[test]
fn a_rate_weight_smooths_the_input_and_the_spec_still_holds_on_the_plant() {
    let (plain, plain_verdicts) = run(settings(0.0, None));
    let (smooth, smooth_verdicts) = run(settings(5.0, None));
    for v in plain_verdicts.iter().chain(&smooth_verdicts) {
        assert!(v.satisfied, "{} robustness {}", v.name, v.robustness);
    }
    let (tv0, tv1) = (total_variation(&plain), total_variation(&smooth));
    assert!(
        tv1 < 0.8 * tv0,
        "total variation {tv0} without, {tv1} with the rate weight"
    );
}

#[test]
fn a_rate_limit_bounds_every_move_including_the_first_against_the_applied_input() {
    let (u, verdicts) = run(settings(0.0, Some(0.6)));
    for v in &verdicts {
        assert!(v.satisfied, "{} robustness {}", v.name, v.robustness);
    }
    // Tolerance: the solver's feasibility tolerance on the rows.
    for (k, w) in u.windows(2).enumerate() {
        assert!(
            (w[1] - w[0]).abs() <= 0.6 + 1e-6,
            "move {k}: {} -> {}",
            w[0],
            w[1]
        );
    }
    let (free, _) = run(settings(0.0, None));
    let largest = free
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max);
    assert!(largest > 0.6, "the limit binds: {largest} without it");
}

#[test]
fn rate_settings_are_checked() {
    let spec = stlc::check_str("room.stl", ROOM, &CheckOptions::default()).unwrap();
    let model = LinearModel::from_toml(MODEL, "room.toml").unwrap();
    let mut bad = settings(-1.0, None);
    assert!(matches!(
        Mpc::new(&spec, &model, bad.clone()),
        Err(MpcError::Setting {
            key: "mpc.rates",
            ..
        })
    ));
    bad = settings(0.0, Some(0.0));
    assert!(matches!(
        Mpc::new(&spec, &model, bad.clone()),
        Err(MpcError::Setting {
            key: "mpc.rate_limits",
            ..
        })
    ));
    bad = settings(0.0, Some(1.0));
    bad.rate_limits[0].input = "t".into();
    assert!(matches!(
        Mpc::new(&spec, &model, bad),
        Err(MpcError::UnknownInput { .. })
    ));
    bad = settings(1.0, None);
    bad.cost.rates[0].input = "nope".into();
    assert!(matches!(
        Mpc::new(&spec, &model, bad),
        Err(MpcError::CostSignal { .. })
    ));
}
