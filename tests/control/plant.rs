//! The plant presets: the facts of docs/plant.md, the derivation of `reconstructed`, the
//! integrator's accuracy, and the errors of bad plant files and bad calls.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use approx::assert_relative_eq;
use stlc::plant::{IntegratorOptions, MAX_POWER, Plant, PlantError};

const X0: f64 = 15.0;
const U_FULL: f64 = 26.5;
const U_LOW: f64 = 21.2;
const W0: f64 = 10.0;
const H: f64 = 60.0;

fn coefficient(p: &Plant, label: &str) -> f64 {
    p.terms()
        .iter()
        .find(|t| t.label.as_deref() == Some(label))
        .unwrap()
        .coefficient
}

/// The five rebalanced rows: diagonal, then the other linear terms.
const ROWS: [(&str, &[&str]); 5] = [
    ("a5", &["a4", "a6"]),
    ("a8", &["a7", "a9", "a16"]),
    ("a18", &["a17", "a19", "a30"]),
    ("a32", &["a31", "a39"]),
    ("a41", &["a40", "a42"]),
];

/// `x` rounded to two significant figures.
fn two_sig(x: f64) -> f64 {
    let e = x.abs().log10().floor() - 1.0;
    (x / 10f64.powf(e)).round() * 10f64.powf(e)
}

/// The output `y` of the paper's single-output plant (no feedthrough) at state `x`.
fn y_of(p: &Plant, x: &[f64]) -> f64 {
    p.outputs_of_state(x)[0]
}

/// The time (s) the output first reaches `level` from a uniform `X0` at input `u`, by
/// 1 s steps and linear interpolation.
fn crossing_time(p: &Plant, u: f64, level: f64) -> Option<f64> {
    let mut x = vec![X0; p.dim()];
    let mut y = y_of(p, &x);
    for k in 0..3600 {
        let next = p.step_signals(&x, &[u], &[W0], 1.0).unwrap().x;
        let y_next = y_of(p, &next);
        if y_next >= level {
            return Some(k as f64 + (level - y) / (y_next - y));
        }
        x = next;
        y = y_next;
    }
    None
}

#[test]
fn table_a_pins_every_temperature_to_the_ambient() {
    let p = Plant::preset("table-a").unwrap();
    let mut x = vec![X0; 6];
    for _ in 0..20 {
        let s = p.step_signals(&x, &[U_FULL], &[W0], H).unwrap();
        assert!(
            (s.outputs_min[0] - 10.004).abs() < 1e-3,
            "{:?}",
            s.outputs_min
        );
        x = s.x;
        assert!((y_of(&p, &x) - 10.004).abs() < 1e-3);
    }
    let mut eig: Vec<f64> = p
        .jacobian_signals(&x, &[U_FULL], &[W0])
        .unwrap()
        .x
        .complex_eigenvalues()
        .iter()
        .map(|c| c.re)
        .collect();
    eig.sort_by(f64::total_cmp);
    let expected = [-3000.0, -3000.0, -2000.0, -240.0, -240.0, -0.098];
    for (got, want) in eig.iter().zip(expected) {
        assert_relative_eq!(*got, want, max_relative = 1e-3);
    }
}

#[test]
fn printed_diagonals_are_minus_the_row_sums_to_two_figures() {
    let p = Plant::preset("table-a").unwrap();
    for (diag, others) in ROWS {
        let sum: f64 = others.iter().map(|l| coefficient(&p, l)).sum();
        assert_eq!(two_sig(-sum), coefficient(&p, diag), "{diag}");
    }
    let r = Plant::preset("reconstructed").unwrap();
    for (diag, others) in ROWS {
        let sum: f64 = others.iter().map(|l| coefficient(&r, l)).sum();
        assert_relative_eq!(-sum, coefficient(&r, diag), max_relative = 1e-12);
    }
}

/// `k(p, q) (q - p)` with `k(p, q) = 1.7e-3 (p + q) + 3e-6 (p^2 + q^2) + 9e-6 p q`.
fn conduction(p: f64, q: f64) -> f64 {
    (1.7e-3 * (p + q) + 3e-6 * (p * p + q * q) + 9e-6 * p * q) * (q - p)
}

#[test]
fn nonlinear_terms_are_temperature_dependent_conduction() {
    for name in ["table-a", "reconstructed"] {
        let p = Plant::preset(name).unwrap();
        let linear_only = |x: &[f64]| {
            // f minus its terms of degree 1 (and the input): the nonlinear part.
            let mut f = p.rhs_signals(x, &[0.0], &[0.0]).unwrap();
            for t in p.terms() {
                if t.exponents.iter().sum::<u32>() == 1 {
                    let (j, _) = t
                        .exponents
                        .iter()
                        .enumerate()
                        .find(|(_, e)| **e == 1)
                        .unwrap();
                    f[t.row] -= t.coefficient * x.get(j).copied().unwrap_or(0.0);
                }
            }
            f
        };
        for x in [
            [15.0, 20.0, 25.0, 30.0, 35.0, 40.0],
            [40.0, 12.0, 33.0, 18.0, 27.0, 10.0],
        ] {
            let nl = linear_only(&x);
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
                // The table-a rows cancel terms of order 3000 x: compare to rounding of those.
                assert!((got - want).abs() < 1e-9, "{name}: {got} vs {want}");
            }
        }
    }
}

#[test]
fn reconstructed_is_derived_from_table_a() {
    let derived = Plant::preset("table-a").unwrap().rebalanced(1e-8);
    let shipped = Plant::preset("reconstructed").unwrap();
    assert_eq!(derived.terms().len(), shipped.terms().len());
    for (d, s) in derived.terms().iter().zip(shipped.terms()) {
        assert_eq!(d.label, s.label);
        assert_eq!(d.exponents, s.exponents);
        assert_relative_eq!(d.coefficient, s.coefficient, max_relative = 1e-12);
    }
}

#[test]
fn reconstructed_heats_like_the_paper() {
    let p = Plant::preset("reconstructed").unwrap();
    let t40 = crossing_time(&p, U_FULL, 40.0).unwrap();
    assert!((t40 - 344.0).abs() < 1.0, "crosses 40 degC at {t40} s");
    let guess = vec![40.0; 6];
    let y_full = p.steady_outputs(U_FULL, W0, &guess).unwrap()[0];
    let y_low = p.steady_outputs(U_LOW, W0, &guess).unwrap()[0];
    assert!((y_full - 44.6).abs() < 0.05, "{y_full}");
    assert!((y_low - 35.7).abs() < 0.05, "{y_low}");
}

#[test]
fn conclusions_do_not_depend_on_the_ambient_scale() {
    let table = Plant::preset("table-a").unwrap();
    let guess = vec![40.0; 6];
    for scale in [10f64.powf(-6.8), 1e-8, 1e-12, 0.0] {
        let p = table.rebalanced(scale);
        let t40 = crossing_time(&p, U_FULL, 40.0).unwrap();
        let y_full = p.steady_outputs(U_FULL, W0, &guess).unwrap()[0];
        let y_low = p.steady_outputs(U_LOW, W0, &guess).unwrap()[0];
        println!("scale {scale:e}: crossing {t40:.1} s, steady {y_full:.3} / {y_low:.3}");
        // The conclusions: the output reaches 40 degC before phi1 starts at 420 s, full power
        // holds it above 40 degC and the lowest running power cannot.
        assert!(t40 < 420.0, "scale {scale:e}: {t40} s");
        assert!(
            y_full > 40.0 && y_low < 40.0,
            "scale {scale:e}: {y_full} {y_low}"
        );
    }
}

/// Largest relative deviation over the 1200 s run (20 periods) between the default
/// tolerances and the reference tolerances.
fn max_relative_error(p: &Plant) -> f64 {
    let inputs = vec![(U_FULL, W0); 20];
    let x0 = vec![X0; p.dim()];
    let run = p
        .simulate(&x0, &inputs, H, &IntegratorOptions::default())
        .unwrap();
    let reference = p
        .simulate(&x0, &inputs, H, &IntegratorOptions::reference())
        .unwrap();
    run.states
        .iter()
        .flatten()
        .zip(reference.states.iter().flatten())
        .map(|(a, b)| ((a - b) / b).abs())
        .fold(0.0, f64::max)
}

#[test]
fn integrator_meets_accuracy_on_1200_s_run() {
    for name in ["reconstructed", "table-a"] {
        let err = max_relative_error(&Plant::preset(name).unwrap());
        println!("{name}: max relative error {err:e}");
        assert!(err < 1e-8, "{name}: {err:e}");
    }
}

#[test]
fn reference_agrees_with_fine_steps() {
    // A second, independent reference: the same run in 1 s periods (step restarts every
    // second, so the step-size sequence differs completely).
    let p = Plant::preset("reconstructed").unwrap();
    let x0 = vec![X0; 6];
    let coarse = p
        .simulate(&x0, &[(U_FULL, W0); 20], H, &IntegratorOptions::reference())
        .unwrap();
    let fine = p
        .simulate(
            &x0,
            &[(U_FULL, W0); 1200],
            1.0,
            &IntegratorOptions::reference(),
        )
        .unwrap();
    for (k, xc) in coarse.states.iter().enumerate() {
        for (a, b) in xc.iter().zip(&fine.states[k * 60]) {
            assert_relative_eq!(*a, *b, max_relative = 1e-10);
        }
    }
}

#[test]
fn output_min_sees_the_dip_inside_a_step() {
    // Heat pump off from a hot tank over cold pipes: the output falls within the period.
    let p = Plant::preset("reconstructed").unwrap();
    let x = [40.0, 10.0, 40.0, 40.0, 40.0, 10.0];
    let s = p.step_signals(&x, &[0.0], &[W0], H).unwrap();
    let output_min = s.outputs_min[0];
    assert!(output_min <= y_of(&p, &s.x) + 1e-12);
    assert!(output_min <= 40.0);
    let fine = p
        .simulate(&x, &[(0.0, W0); 60], 1.0, &IntegratorOptions::default())
        .unwrap();
    let sampled_min = fine
        .states
        .iter()
        .map(|x| y_of(&p, x))
        .fold(f64::INFINITY, f64::min);
    assert!(output_min <= sampled_min + 1e-9);
    assert!(output_min > sampled_min - 1e-3);
}

#[test]
fn step_rejects_bad_calls() {
    let p = Plant::preset("reconstructed").unwrap();
    assert!(matches!(
        p.step_signals(&[15.0; 5], &[26.5], &[10.0], 60.0),
        Err(PlantError::StateLength {
            expected: 6,
            got: 5
        })
    ));
    assert!(matches!(
        p.step_signals(
            &[15.0, f64::NAN, 15.0, 15.0, 15.0, 15.0],
            &[26.5],
            &[10.0],
            60.0
        ),
        Err(PlantError::NonFiniteInput { .. })
    ));
    assert!(matches!(
        p.step_signals(&[15.0; 6], &[f64::INFINITY], &[10.0], 60.0),
        Err(PlantError::NonFiniteInput { .. })
    ));
    assert!(matches!(
        p.step_signals(&[15.0; 6], &[26.5], &[10.0], 0.0),
        Err(PlantError::BadStep { .. })
    ));
    assert!(matches!(
        p.step_signals(&[15.0; 6], &[26.5], &[10.0], f64::NAN),
        Err(PlantError::BadStep { .. })
    ));
}

const MINIMAL: &str = r#"
name = "tiny"
schema = "stlc.plant"
version = 1
[time]
unit = "s"
[[state]]
name = "T"
unit = "degC"
[input]
name = "q"
unit = "kW"
[disturbance]
name = "Ta"
unit = "degC"
[output]
name = "y"
unit = "degC"
coefficients = { T = 1.0 }
[[equation]]
state = "T"
terms = [
  { coefficient = -0.1, powers = { T = 1 } },
  { coefficient = 0.1, powers = { Ta = 1 } },
  { coefficient = 0.5, powers = { q = 1 } },
]
"#;

#[test]
fn a_plant_file_is_data() {
    // dT/dt = -0.1 (T - Ta) + 0.5 q: exact solution T(t) = T* + (T0 - T*) e^{-0.1 t}.
    let p = Plant::from_toml_str(MINIMAL, "tiny.toml").unwrap();
    assert_eq!(p.dim(), 1);
    let s = p.step_signals(&[20.0], &[1.0], &[10.0], 30.0).unwrap();
    let t_star = 10.0 + 5.0;
    let exact = t_star + (20.0 - t_star) * (-3.0f64).exp();
    assert_relative_eq!(s.x[0], exact, max_relative = 1e-9);
    assert_relative_eq!(s.outputs_min[0], exact, max_relative = 1e-9);
}

fn load_err(text: &str) -> PlantError {
    Plant::from_toml_str(text, "bad.toml").unwrap_err()
}

#[test]
fn bad_plant_files_are_typed_errors() {
    assert!(matches!(
        load_err(&MINIMAL.replace("powers = { Ta = 1 }", "powers = { Tb = 1 }")),
        PlantError::UnknownVariable { name, .. } if name == "Tb"
    ));
    assert!(matches!(
        load_err(&MINIMAL.replace("name = \"q\"", "name = \"T\"")),
        PlantError::DuplicateVariable { name } if name == "T"
    ));
    assert!(matches!(
        load_err(&MINIMAL.replace("state = \"T\"", "state = \"q\"")),
        PlantError::EquationCount { count: 0, .. }
    ));
    assert!(matches!(
        load_err(&MINIMAL.replace("coefficient = -0.1", "coefficient = nan")),
        PlantError::NonFiniteCoefficient { .. }
    ));
    // A power beyond `MAX_POWER`, including one that does not fit `powi`'s `i32`.
    for power in [MAX_POWER + 1, u32::MAX] {
        assert!(matches!(
            load_err(&MINIMAL.replace("powers = { T = 1 }", &format!("powers = {{ T = {power} }}"))),
            PlantError::PowerTooLarge { power: p, max: MAX_POWER, equation } if p == power && equation == "T"
        ));
    }
    assert!(
        Plant::from_toml_str(
            &MINIMAL.replace(
                "powers = { T = 1 }",
                &format!("powers = {{ T = {MAX_POWER} }}")
            ),
            "ok.toml"
        )
        .is_ok()
    );
    assert!(matches!(
        load_err(&MINIMAL.replace("version = 1", "version = 7")),
        PlantError::Schema { version: 7, .. }
    ));
    assert!(matches!(
        load_err(&MINIMAL.replace("coefficient = -0.1,", "coefficient = ,")),
        PlantError::Syntax { at: Some(_), .. }
    ));
    assert!(matches!(
        Plant::load("no-such-plant"),
        Err(PlantError::UnknownPreset { .. })
    ));
}

#[test]
fn error_codes_are_stable() {
    use miette::Diagnostic;
    let e = Plant::load("no-such-plant").unwrap_err();
    assert_eq!(e.code().unwrap().to_string(), "stlc::plant::unknown_preset");
    assert_eq!(e.to_string(), "unknown plant `no-such-plant`");
    assert!(e.help().unwrap().to_string().contains("`reconstructed`"));
}
