//! The `calibrated` preset: its derivation from `table-a` (checked against the values of
//! issue 16), the balance rule it completes, and the facts of docs/plant.md (holding power,
//! steady states, reach times, heating order).
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use approx::assert_relative_eq;
use stlc::koopman::{Nominal, operating_point};
use stlc::plant::{
    CALIBRATED_TANK_FACTOR, HEAT_PUMP_AMBIENT_LABEL, HEAT_PUMP_STATE, IntegratorOptions, Plant,
    PlantError, TANK_STATES,
};

const U_FULL: f64 = 26.5;
const U_LOW: f64 = 21.2;
const W0: f64 = 10.0;
const H: f64 = 60.0;
/// The reference temperature of the cost and the threshold of phi1.
const Y_REF: f64 = 40.0;

fn preset(name: &str) -> Plant {
    Plant::preset(name).unwrap()
}

fn coefficient(p: &Plant, label: &str) -> f64 {
    p.terms()
        .iter()
        .find(|t| t.label.as_deref() == Some(label))
        .unwrap_or_else(|| panic!("no term `{label}` in `{}`", p.name()))
        .coefficient
}

/// The values issue 16 lists for checking the derivation (the conduction nonlinearity by its
/// examples there; the test `conduction_is_scaled_by_the_tank_factor` covers all of it).
const ISSUE_VALUES: &[(&str, f64)] = &[
    ("a1", -0.098),
    ("a2", 0.04),
    ("a3", 0.098),
    ("a43", 0.058),
    ("a4", 3.8),
    ("a40", 3.8),
    ("a5", -3.8000024),
    ("a41", -3.8000024),
    ("a6", 2.4e-6),
    ("a42", 2.4e-6),
    ("a7", 0.0135),
    ("a8", -0.5085135),
    ("a9", 0.495),
    ("a17", 0.495),
    ("a19", 0.495),
    ("a31", 0.495),
    ("a18", -0.990009),
    ("a32", -0.4950135),
    ("a16", 1.35e-5),
    ("a39", 1.35e-5),
    ("a30", 9.0e-6),
    ("a10", -7.65e-4),
    ("a34", -7.65e-4),
    ("a21", -1.53e-3),
    ("a12", -2.7e-6),
    ("a14", -1.35e-6),
];

#[test]
fn calibrated_is_derived_from_table_a() {
    let derived = preset("table-a")
        .calibrated(CALIBRATED_TANK_FACTOR)
        .unwrap();
    let shipped = preset("calibrated");
    assert_eq!(derived.terms().len(), shipped.terms().len());
    assert_eq!(shipped.terms().len(), preset("table-a").terms().len() + 1);
    for (d, s) in derived.terms().iter().zip(shipped.terms()) {
        assert_eq!(d.label, s.label);
        assert_eq!(d.row, s.row);
        assert_eq!(d.exponents, s.exponents);
        assert_relative_eq!(d.coefficient, s.coefficient, max_relative = 1e-12);
    }
    for (label, value) in ISSUE_VALUES {
        assert_relative_eq!(coefficient(&shipped, label), *value, max_relative = 1e-12);
    }
}

#[test]
fn the_derivation_steps_touch_only_their_rows() {
    let reconstructed = preset("reconstructed");
    let calibrated = preset("calibrated");
    let tank_rows: Vec<usize> = TANK_STATES
        .iter()
        .map(|s| {
            calibrated
                .states()
                .iter()
                .position(|v| v.name == *s)
                .unwrap()
        })
        .collect();
    for t in reconstructed.terms() {
        let label = t.label.as_deref().unwrap();
        let want = if tank_rows.contains(&t.row) {
            t.coefficient * CALIBRATED_TANK_FACTOR
        } else {
            t.coefficient
        };
        assert_relative_eq!(coefficient(&calibrated, label), want, max_relative = 1e-12);
    }
    // The one new term: the heat pump's ambient term, linear in w alone.
    let new: Vec<_> = calibrated
        .terms()
        .iter()
        .filter(|t| t.label.as_deref() == Some(HEAT_PUMP_AMBIENT_LABEL))
        .collect();
    assert_eq!(new.len(), 1);
    assert_eq!(new[0].row, 0);
    assert_eq!(new[0].exponents, vec![0, 0, 0, 0, 0, 0, 0, 1]);
}

/// The diagonal of `row` plus the row's other terms linear in one state or in `w`: zero when
/// the row is balanced (`x = w` everywhere is its rest state at `u = 0`).
fn imbalance(p: &Plant, row: usize) -> f64 {
    p.terms()
        .iter()
        .filter(|t| t.row == row && t.exponents.iter().sum::<u32>() == 1)
        .filter(|t| t.exponents[p.dim()] == 0)
        .map(|t| t.coefficient)
        .sum()
}

#[test]
fn every_row_but_the_printed_heat_pump_is_balanced() {
    // Five of the six rows of `reconstructed` follow the balance rule; the heat pump, whose
    // printed equation has no ambient term, is off by a1 + a2 = -0.058.
    let reconstructed = preset("reconstructed");
    assert_relative_eq!(imbalance(&reconstructed, 0), -0.058, max_relative = 1e-12);
    for row in 1..6 {
        assert!(imbalance(&reconstructed, row).abs() < 1e-12, "row {row}");
    }
    // `calibrated` completes it: every row is balanced, so at u = 0 the whole plant rests at
    // the ambient temperature (the conduction nonlinearity vanishes between equal
    // temperatures), where `reconstructed`'s heat pump relaxes to 0 degC.
    let calibrated = preset("calibrated");
    for row in 0..6 {
        assert!(imbalance(&calibrated, row).abs() < 1e-12, "row {row}");
    }
    let rest = calibrated.rhs_signals(&[W0; 6], &[0.0], &[W0]).unwrap();
    assert!(rest.iter().all(|f| f.abs() < 1e-12), "{rest:?}");
    let rest = reconstructed.rhs_signals(&[W0; 6], &[0.0], &[W0]).unwrap();
    assert_relative_eq!(rest[0], -0.058 * W0, max_relative = 1e-12);
}

#[test]
fn balancing_an_unknown_state_is_a_typed_error() {
    let p = preset("table-a");
    assert!(matches!(
        p.with_balancing_ambient("x7", "a43"),
        Err(PlantError::UnknownVariable { name, .. }) if name == "x7"
    ));
    assert!(matches!(
        p.with_scaled_equations(&["x3", "tank"], 0.5),
        Err(PlantError::UnknownVariable { name, .. }) if name == "tank"
    ));
    // A balanced row is unchanged by balancing it again.
    let c = preset("calibrated");
    let again = c
        .with_balancing_ambient(HEAT_PUMP_STATE, HEAT_PUMP_AMBIENT_LABEL)
        .unwrap();
    assert_eq!(again.terms().len(), c.terms().len());
    assert_relative_eq!(
        coefficient(&again, "a43"),
        coefficient(&c, "a43"),
        max_relative = 1e-15
    );
}

/// `k(p, q) (q - p)` with `k(p, q) = 1.7e-3 (p + q) + 3e-6 (p^2 + q^2) + 9e-6 p q`: the
/// printed conduction between neighbouring layers (tests/control/plant.rs).
fn conduction(p: f64, q: f64) -> f64 {
    (1.7e-3 * (p + q) + 3e-6 * (p * p + q * q) + 9e-6 * p * q) * (q - p)
}

#[test]
fn conduction_is_scaled_by_the_tank_factor() {
    let p = preset("calibrated");
    for x in [
        [15.0, 20.0, 25.0, 30.0, 35.0, 40.0],
        [40.0, 12.0, 33.0, 18.0, 27.0, 10.0],
    ] {
        // f at u = w = 0 minus its linear terms: the nonlinear part.
        let mut nl = p.rhs_signals(&x, &[0.0], &[0.0]).unwrap();
        for t in p.terms() {
            if t.exponents.iter().sum::<u32>() == 1 {
                let j = t.exponents.iter().position(|e| *e == 1).unwrap();
                nl[t.row] -= t.coefficient * x.get(j).copied().unwrap_or(0.0);
            }
        }
        let (x3, x4, x5) = (x[2], x[3], x[4]);
        let want = [
            0.0,
            0.0,
            conduction(x3, x4),
            conduction(x4, x3) + conduction(x4, x5),
            conduction(x5, x4),
            0.0,
        ];
        for (got, want) in nl.iter().zip(want) {
            assert!(
                (got - CALIBRATED_TANK_FACTOR * want).abs() < 1e-12,
                "{got} vs {want}"
            );
        }
    }
}

/// The input whose equilibrium has output `y` at `w = W0`.
fn holding_power(p: &Plant, y: f64) -> f64 {
    operating_point(p, Nominal::Output(y), W0, U_LOW).unwrap().u
}

fn steady_output(p: &Plant, u: f64) -> f64 {
    p.steady_outputs(u, W0, &[Y_REF; 6]).unwrap()[0]
}

#[test]
fn the_heat_pumps_ambient_term_puts_the_holding_power_below_the_on_band() {
    // `reconstructed` holds 40 degC at 23.76 kW, inside the on-band [21.2, 26.5] kW: a
    // constant input is the optimum and nothing cycles. With a43, 40 degC needs less than the
    // lowest running power, so the pump must switch off now and then.
    let reconstructed = preset("reconstructed");
    let calibrated = preset("calibrated");
    let u_r = holding_power(&reconstructed, Y_REF);
    let u_c = holding_power(&calibrated, Y_REF);
    println!("holding power for 40 degC: reconstructed {u_r:.4} kW, calibrated {u_c:.4} kW");
    assert!((u_r - 23.76).abs() < 0.005, "{u_r}");
    assert!((u_c - 17.84).abs() < 0.005, "{u_c}");
    assert!(u_c < U_LOW && U_LOW < u_r);

    // Steady outputs at the ends of the on-band: the lowest running power settles near the
    // paper's 45 degC ceiling.
    let (low, full) = (
        steady_output(&calibrated, U_LOW),
        steady_output(&calibrated, U_FULL),
    );
    println!("calibrated steady y: {low:.4} degC at 21.2 kW, {full:.4} degC at 26.5 kW");
    assert!((low - 45.66).abs() < 0.005, "{low}");
    assert!((full - 54.57).abs() < 0.005, "{full}");

    // The tank factor scales whole rows, so it moves no equilibrium: the steady states are
    // those of `reconstructed` with a43 alone.
    let a43_only = preset("table-a").calibrated(1.0).unwrap();
    for u in [U_LOW, U_FULL] {
        assert_relative_eq!(
            steady_output(&a43_only, u),
            steady_output(&calibrated, u),
            max_relative = 1e-9
        );
    }
    assert_relative_eq!(holding_power(&a43_only, Y_REF), u_c, max_relative = 1e-9);
}

/// The time (s) the output first reaches `level` from a uniform `x0` at input `u`, by 1 s
/// steps and linear interpolation.
fn crossing_time(p: &Plant, x0: f64, u: f64, level: f64) -> Option<f64> {
    let mut x = vec![x0; p.dim()];
    let mut y = p.outputs_of_state(&x)[0];
    for k in 0..3600 {
        let next = p.step_signals(&x, &[u], &[W0], 1.0).unwrap().x;
        let y_next = p.outputs_of_state(&next)[0];
        if y_next >= level {
            return Some(k as f64 + (level - y) / (y_next - y));
        }
        x = next;
        y = y_next;
    }
    None
}

/// Reach-40 times (s) at full power from 5, 10, .., 35 degC that issue 16 reports from an
/// independent implementation of the plant.
const ISSUE_REACH_TIMES: [f64; 7] = [488.0, 447.0, 401.0, 348.0, 287.0, 216.0, 127.0];

#[test]
fn reach_times_at_full_power() {
    let p = preset("calibrated");
    let without_factor = preset("table-a").calibrated(1.0).unwrap();
    for (i, want) in ISSUE_REACH_TIMES.iter().enumerate() {
        let x0 = 5.0 * (i as f64 + 1.0);
        let t = crossing_time(&p, x0, U_FULL, Y_REF).unwrap();
        let t1 = crossing_time(&without_factor, x0, U_FULL, Y_REF).unwrap();
        println!("from {x0} degC: calibrated {t:.1} s, a43 alone {t1:.1} s (issue: {want} s)");
        assert!(
            (t - want).abs() < 1.0,
            "from {x0} degC: {t} s, issue {want} s"
        );
        // a43 alone heats too fast: the factor is what slows the tank down.
        assert!(t1 < t);
    }
}

/// The first time (s) state `i` reaches `level` at full power from 15 degC, by 1 s steps.
fn state_crossing(p: &Plant, i: usize, level: f64) -> f64 {
    let mut x = vec![15.0; p.dim()];
    for k in 0..3600 {
        x = p.step_signals(&x, &[U_FULL], &[W0], 1.0).unwrap().x;
        if x[i] >= level {
            return k as f64 + 1.0;
        }
    }
    f64::INFINITY
}

#[test]
fn heating_order_of_fig_2() {
    // The paper: "the water temperature increases in the order of pipe 1, first to third
    // layer of the tank, and pipe 2" (x2, x3, x4, x5, x6).
    let p = preset("calibrated");
    let order = [1, 2, 3, 4, 5];
    let times: Vec<f64> = order.iter().map(|&i| state_crossing(&p, i, 30.0)).collect();
    println!("x2..x6 reach 30 degC at {times:?} s");
    assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
}

#[test]
fn integrator_meets_accuracy_on_calibrated() {
    let p = preset("calibrated");
    let inputs = vec![(U_FULL, W0); 20];
    let x0 = vec![15.0; 6];
    let run = p
        .simulate(&x0, &inputs, H, &IntegratorOptions::default())
        .unwrap();
    let reference = p
        .simulate(&x0, &inputs, H, &IntegratorOptions::reference())
        .unwrap();
    let err = run
        .states
        .iter()
        .flatten()
        .zip(reference.states.iter().flatten())
        .map(|(a, b)| ((a - b) / b).abs())
        .fold(0.0, f64::max);
    println!("calibrated: max relative error {err:e}");
    assert!(err < 1e-8, "{err:e}");
}
