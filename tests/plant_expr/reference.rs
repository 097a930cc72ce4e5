//! `plants/two-tanks.toml` simulated by `Plant::simulate_signals` against SciPy's
//! `solve_ivp` (Radau, rtol 1e-10, atol 1e-12; `scripts/reference-two-tanks.py`), over
//! 600 s in 60 periods of 10 s with the inputs of the fixture held per period.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use stlc::plant::{IntegratorOptions, Method, Plant};

/// The agreement required (cm, the levels' unit): the 1e-6.
const AGREEMENT_CM: f64 = 1e-6;

/// One row of the fixture: time, inputs `(q1, v)`, disturbance `qd`, levels `(h1, h2)`.
struct Row {
    t: f64,
    u: Vec<f64>,
    w: Vec<f64>,
    h: Vec<f64>,
}

fn reference() -> Vec<Row> {
    let text = include_str!("../fixtures/plant/two-tanks-reference.csv");
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    assert_eq!(lines.next(), Some("t,q1,v,qd,h1,h2"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
            Row {
                t: v[0],
                u: vec![v[1], v[2]],
                w: vec![v[3]],
                h: vec![v[4], v[5]],
            }
        })
        .collect()
}

fn plant() -> Plant {
    Plant::from_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/plants/two-tanks.toml"
    )))
    .unwrap()
}

/// The largest difference to the reference over every sample and both levels.
fn max_difference(opts: &IntegratorOptions) -> f64 {
    let rows = reference();
    assert_eq!(rows.len(), 61);
    assert_eq!(rows.last().unwrap().t, 600.0);
    let period = rows[1].t - rows[0].t;
    let schedule: Vec<(Vec<f64>, Vec<f64>)> = rows[..rows.len() - 1]
        .iter()
        .map(|r| (r.u.clone(), r.w.clone()))
        .collect();
    let states = plant()
        .simulate_signals(&rows[0].h, &schedule, period, opts)
        .unwrap();
    assert_eq!(states.len(), rows.len());
    let mut worst = 0.0_f64;
    for (row, x) in rows.iter().zip(&states) {
        for (a, b) in x.iter().zip(&row.h) {
            worst = worst.max((a - b).abs());
        }
    }
    worst
}

#[test]
fn two_tanks_agree_with_scipy_radau_within_1e_6_over_600_s() {
    for (name, opts) in [
        ("default (auto: DOP853 here)", IntegratorOptions::default()),
        (
            "implicit ESDIRK with the AD Jacobian",
            IntegratorOptions {
                method: Method::Implicit,
                ..IntegratorOptions::default()
            },
        ),
        ("reference tolerance", IntegratorOptions::reference()),
    ] {
        let worst = max_difference(&opts);
        println!("{name}: max |h - h_scipy| = {worst:.3e} cm");
        assert!(worst <= AGREEMENT_CM, "{name}: {worst:.3e} cm");
    }
}

#[test]
fn the_levels_stay_non_negative_when_the_tanks_empty() {
    // Pump off, valve fully open, no inflow, from low levels: both tanks empty within the
    // run, and `sqrt(2 g max(h, 0))` holds them at 0 (within the integrator's tolerance).
    let p = plant();
    let schedule = vec![(vec![0.0, 1.0], vec![0.0]); 60];
    let states = p
        .simulate_signals(&[3.0, 1.0], &schedule, 10.0, &IntegratorOptions::default())
        .unwrap();
    let last = states.last().unwrap();
    for h in last {
        assert!(h.abs() < 1e-6, "{last:?}");
    }
    for x in &states {
        assert!(x.iter().all(|h| *h > -1e-6), "{x:?}");
    }
}

#[test]
fn linearisation_and_equilibrium_use_the_ad_jacobian() {
    let p = plant();
    // At q1 = 12 cm^3/s, v = 1, qd = 1 cm^3/s the levels settle where inflow = outflow:
    // h1 = (q1 / a1)^2 / (2 g), h2 = ((q1 + qd) / a2)^2 / (2 g).
    let (a1, a2, g) = (0.071_f64, 0.09_f64, 981.0_f64);
    let h1 = (12.0 / a1).powi(2) / (2.0 * g);
    let h2 = (13.0 / a2).powi(2) / (2.0 * g);
    let f = p.rhs_signals(&[h1, h2], &[12.0, 1.0], &[1.0]).unwrap();
    assert!(f.iter().all(|v| v.abs() < 1e-12), "{f:?}");
    let j = p.jacobian_signals(&[h1, h2], &[12.0, 1.0], &[1.0]).unwrap();
    // d(dh1/dt)/dh1 = -a1 sqrt(2 g) / (2 A1 sqrt(h1)).
    let expected = -a1 * (2.0 * g).sqrt() / (2.0 * 28.0 * h1.sqrt());
    assert!(
        (j.x[(0, 0)] - expected).abs() < 1e-12 * expected.abs(),
        "{}",
        j.x
    );
    assert_eq!(j.x[(0, 1)], 0.0);
    // d(dh2/dt)/dqd = 1 / A2, d(dh1/dt)/dq1 = 1 / A1.
    assert!((j.disturbances[(1, 0)] - 1.0 / 32.0).abs() < 1e-15);
    assert!((j.inputs[(0, 0)] - 1.0 / 28.0).abs() < 1e-15);
}
