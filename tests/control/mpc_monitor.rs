//! The monitor hosted by the controller core (`MpcSettings::monitor`): the verdicts it
//! reports as the run goes, plus those of `finish_monitor`, are exactly the offline
//! monitor's on the measured signals, at every sample and for every requirement.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use stlc::monitor::{self, Decided, MonitorOptions, Trace};
use stlc::mpc::CostSettings;
use stlc::{CheckOptions, LinearModel, Measurement, Mpc, MpcSettings};

const ROOM: &str = "period 60 s;
input q : kW in [0, 5];
output t : degC in [0, 40];
disturbance t_out : degC;
spec comfort = always[0 s, 5 min] (t >= 20 degC);
spec warm_soon = eventually[0 s, 3 min] (t >= 21.5 degC);
spec cap = q <= 4 kW;
spec recent = historically[0 s, 2 min] (q <= 4.5 kW);";

const MODEL: &str = r#"schema = "stlc.model"
version = 1
period_s = 60.0
inputs = [{ name = "q", unit = "kW" }]
states = [{ name = "t", unit = "degC" }]
disturbances = [{ name = "t_out", unit = "degC" }]
a = [[0.9]]
b = [[0.5]]
e = [[0.1]]"#;

#[test]
fn hosted_verdicts_equal_the_offline_monitor_on_the_measured_signals() {
    let spec = stlc::check_str("room.stl", ROOM, &CheckOptions::default()).unwrap();
    let model = LinearModel::from_toml(MODEL, "room.toml").unwrap();
    let settings = MpcSettings {
        horizon: 6,
        cost: CostSettings::quadratic(&[("t", 1.0, 21.0)], &[("q", 0.1)]),
        monitor: true,
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(&spec, &model, settings).unwrap();
    assert_eq!(
        mpc.monitored_requirements(),
        ["comfort", "warm_soon", "cap", "recent"]
    );

    let samples = 14;
    let (mut t, mut ts, mut qs, mut outs) = (19.0_f64, vec![], vec![], vec![]);
    let mut hosted: Vec<Decided> = Vec::new();
    for k in 0..samples {
        // The outside temperature varies, so the verdicts are not all alike.
        let t_out = 5.0 + f64::from(k % 4);
        let decision = mpc
            .plan(k, &Measurement::constant(vec![t], &[t_out], 6))
            .unwrap();
        // Verdicts arrive one sample late (the applied input of k - 1 is final at k), never
        // ahead of what is known.
        assert!(decision.verdicts.iter().all(|d| d.sample < u64::from(k)));
        hosted.extend(decision.verdicts.iter().copied());
        let q = decision.inputs().unwrap()[0];
        ts.push(t);
        qs.push(q);
        outs.push(t_out);
        t = 0.9 * t + 0.5 * q + 0.1 * t_out;
    }
    hosted.extend(mpc.finish_monitor().unwrap());

    let id = |name: &str| spec.signal_by_name(name).unwrap();
    let trace = Trace::new([(id("t"), ts), (id("q"), qs), (id("t_out"), outs)]).unwrap();
    let order = monitor::in_source_order(&spec);
    let offline =
        monitor::evaluate_full(&spec, &order, &trace, &MonitorOptions::default()).unwrap();
    assert_eq!(hosted.len(), offline.len() * samples as usize);
    for (r, verdict) in offline.iter().enumerate() {
        let mut mine: Vec<&Decided> = hosted.iter().filter(|d| d.requirement == r).collect();
        mine.sort_by_key(|d| d.sample);
        assert_eq!(mine.len(), samples as usize, "{}", verdict.name);
        for (k, d) in mine.iter().enumerate() {
            assert_eq!(d.sample, k as u64);
            assert_eq!(d.satisfied, verdict.satisfied[k], "{} at {k}", verdict.name);
            assert_eq!(
                d.robustness, verdict.robustness[k],
                "{} at {k}",
                verdict.name
            );
        }
    }
    // Both outcomes occur, so the comparison is not vacuous.
    assert!(hosted.iter().any(|d| d.satisfied) && hosted.iter().any(|d| !d.satisfied));
}

#[test]
fn without_the_setting_there_are_no_verdicts() {
    let spec = stlc::check_str("room.stl", ROOM, &CheckOptions::default()).unwrap();
    let model = LinearModel::from_toml(MODEL, "room.toml").unwrap();
    let settings = MpcSettings {
        horizon: 6,
        cost: CostSettings::quadratic(&[("t", 1.0, 21.0)], &[("q", 0.1)]),
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(&spec, &model, settings).unwrap();
    for k in 0..3 {
        let d = mpc
            .plan(k, &Measurement::constant(vec![21.0], &[5.0], 6))
            .unwrap();
        assert!(d.verdicts.is_empty());
    }
    assert!(mpc.finish_monitor().unwrap().is_empty());
    assert!(mpc.monitored_requirements().is_empty());
}

/// A run with an end: `plan` stops before the last sample, `finish_run` measures it.
const ROOM_END: &str = "period 60 s;
input q : kW in [0, 5];
output t : degC in [0, 40];
disturbance t_out : degC;
spec comfort = always[0 s, end] (t >= 20 degC);
spec low = historically[0 s, 1 min] (q <= 4 kW);";

fn room_with_end() -> (stlc::hir::Spec, Mpc) {
    let spec = stlc::check_str("room.stl", ROOM_END, &CheckOptions::default()).unwrap();
    let model = LinearModel::from_toml(MODEL, "room.toml").unwrap();
    let settings = MpcSettings {
        horizon: 4,
        end_s: Some(360.0),
        cost: CostSettings::quadratic(&[("t", 1.0, 21.0)], &[("q", 0.1)]),
        monitor: true,
        ..MpcSettings::default()
    };
    let mpc = Mpc::new(&spec, &model, settings).unwrap();
    (spec, mpc)
}

#[test]
fn finish_run_shows_the_hosted_monitor_the_last_sample_of_a_run_with_an_end() {
    let (spec, mut mpc) = room_with_end();
    assert_eq!(mpc.end_sample(), Some(6));
    let (mut t, mut ts, mut qs, mut outs) = (21.0_f64, vec![], vec![], vec![]);
    let mut hosted: Vec<Decided> = Vec::new();
    let mut planned_last = None;
    for k in 0..6 {
        let d = mpc
            .plan(k, &Measurement::constant(vec![t], &[5.0], 4))
            .unwrap();
        hosted.extend(d.verdicts.iter().copied());
        let q = d.inputs().unwrap()[0];
        planned_last = d.planned_inputs[0].get(1).copied();
        ts.push(t);
        qs.push(q);
        outs.push(5.0);
        t = 0.9 * t + 0.5 * q + 0.1 * 5.0;
    }
    // Sample 6 is past the end for `plan`, and its help names the way out.
    let err = mpc
        .plan(6, &Measurement::constant(vec![t], &[5.0], 4))
        .unwrap_err();
    assert!(matches!(err, stlc::mpc::MpcError::PastEnd { .. }));
    // The plant fell below 20 degC at the last sample: only that sample violates `comfort`.
    let last = 19.0;
    hosted.extend(
        mpc.finish_run(6, &Measurement::constant(vec![last], &[5.0], 1))
            .unwrap(),
    );
    ts.push(last);
    qs.push(planned_last.unwrap());
    outs.push(5.0);

    let id = |name: &str| spec.signal_by_name(name).unwrap();
    let trace = Trace::new([(id("t"), ts), (id("q"), qs), (id("t_out"), outs)]).unwrap();
    let order = monitor::in_source_order(&spec);
    let offline =
        monitor::evaluate_full(&spec, &order, &trace, &MonitorOptions::default()).unwrap();
    assert!(
        !offline[0].satisfied[0],
        "the measured trace violates comfort"
    );
    assert_eq!(hosted.len(), offline.len() * 7);
    for (r, verdict) in offline.iter().enumerate() {
        let mut mine: Vec<&Decided> = hosted.iter().filter(|d| d.requirement == r).collect();
        mine.sort_by_key(|d| d.sample);
        let rob: Vec<f64> = mine.iter().map(|d| d.robustness).collect();
        let sat: Vec<bool> = mine.iter().map(|d| d.satisfied).collect();
        assert_eq!(rob, verdict.robustness, "{}", verdict.name);
        assert_eq!(sat, verdict.satisfied, "{}", verdict.name);
    }
    // The run is over: the controller starts again at sample 0.
    assert_eq!(mpc.next_sample(), 0);
    assert!(
        mpc.plan(0, &Measurement::constant(vec![21.0], &[5.0], 4))
            .is_ok()
    );
}

#[test]
fn finish_run_checks_its_sample_and_measurement() {
    let (_, mut mpc) = room_with_end();
    // Nothing planned yet: nothing to judge, no verdict.
    assert!(
        mpc.finish_run(0, &Measurement::constant(vec![21.0], &[5.0], 1))
            .unwrap()
            .is_empty()
    );
    mpc.plan(0, &Measurement::constant(vec![21.0], &[5.0], 4))
        .unwrap();
    let m = |x: f64, w: Vec<Vec<f64>>| Measurement {
        state: vec![x],
        forecast: w,
    };
    use stlc::mpc::MpcError;
    assert!(matches!(
        mpc.finish_run(3, &m(21.0, vec![vec![5.0]])),
        Err(MpcError::SampleOrder {
            expected: 1,
            found: 3
        })
    ));
    assert!(matches!(
        mpc.finish_run(1, &m(f64::NAN, vec![vec![5.0]])),
        Err(MpcError::NonFinite { .. })
    ));
    assert!(matches!(
        mpc.finish_run(1, &m(21.0, vec![vec![]])),
        Err(MpcError::NonFinite { .. })
    ));
    assert!(matches!(
        mpc.finish_run(1, &m(21.0, vec![])),
        Err(MpcError::Length { .. })
    ));
    // A refused call changes nothing: the run can still be finished.
    assert_eq!(
        mpc.finish_run(1, &m(21.0, vec![vec![5.0]])).unwrap().len(),
        4
    );
}
