//! The generalised plant forms: several inputs and disturbances in the polynomial form, LTI
//! plant files (against the exact zero-order hold of nalgebra's matrix exponential), their
//! errors (rendered, with file and line), and the disturbance series from CSV.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use crate::common::render;
use approx::assert_relative_eq;
use nalgebra::{DMatrix, DVector};
use stlc::plant::{DisturbanceSeries, Extrapolation, Plant, PlantError, SeriesError};

/// Two states, two inputs, two disturbances, written in the polynomial form.
const POLY: &str = r#"
name = "mixer"
schema = "stlc.plant"
version = 1
[time]
unit = "s"
[[state]]
name = "a"
unit = "degC"
[[state]]
name = "b"
unit = "degC"
[[input]]
name = "p"
unit = "kW"
[[input]]
name = "r"
unit = "kW"
[[disturbance]]
name = "v"
unit = "degC"
[[disturbance]]
name = "z"
unit = "degC"
[[output]]
name = "ya"
unit = "degC"
coefficients = { a = 1.0 }
[[output]]
name = "yab"
unit = "degC"
coefficients = { a = 0.5, b = 0.5 }
feedthrough = { r = 2.0 }
[[equation]]
state = "a"
terms = [
  { coefficient = -0.1, powers = { a = 1 } },
  { coefficient = 0.2, powers = { p = 1 } },
  { coefficient = 0.05, powers = { v = 1 } },
]
[[equation]]
state = "b"
terms = [
  { coefficient = -0.01, powers = { b = 2 } },
  { coefficient = 0.3, powers = { r = 1, z = 1 } },
]
"#;

#[test]
fn polynomial_plant_with_several_inputs_and_disturbances() {
    let p = Plant::from_toml_str(POLY, "mixer.toml").unwrap();
    assert_eq!(p.inputs().len(), 2);
    assert_eq!(p.disturbances().len(), 2);
    assert_eq!(p.outputs().len(), 2);
    let (x, u, w) = ([2.0, 3.0], [1.5, 0.5], [4.0, -1.0]);
    let f = p.rhs_signals(&x, &u, &w).unwrap();
    assert_relative_eq!(
        f[0],
        -0.1 * 2.0 + 0.2 * 1.5 + 0.05 * 4.0,
        max_relative = 1e-15
    );
    assert_relative_eq!(f[1], -0.01 * 9.0 - 0.3 * 0.5, max_relative = 1e-15);
    let jac = p.jacobian_signals(&x, &u, &w).unwrap();
    assert_relative_eq!(jac.inputs[(0, 0)], 0.2);
    assert_relative_eq!(jac.inputs[(1, 1)], -0.3);
    assert_relative_eq!(jac.disturbances[(1, 1)], 0.3 * 0.5);
    assert_relative_eq!(jac.x[(1, 1)], -0.02 * 3.0);
    // The output with feedthrough needs the input.
    assert!(p.has_feedthrough());
    let y = p.outputs_of(&x, &u);
    assert_relative_eq!(y[1], 0.5 * 2.0 + 0.5 * 3.0 + 2.0 * 0.5);
    // One step: the extrema over the step bracket both ends, per output.
    let s = p.step_signals(&x, &u, &w, 5.0).unwrap();
    let y1 = p.outputs_of(&s.x, &u);
    for i in 0..2 {
        let (lo, hi) = (s.outputs_min[i], s.outputs_max[i]);
        assert!(lo <= y[i].min(y1[i]) + 1e-12 && hi >= y[i].max(y1[i]) - 1e-12);
    }
    // `a` is linear: a(t) = a_inf + (a0 - a_inf) e^{-0.1 t} with a_inf = (0.3 + 0.2) / 0.1.
    let a_inf = (0.2 * 1.5 + 0.05 * 4.0) / 0.1;
    assert_relative_eq!(
        s.x[0],
        a_inf + (2.0 - a_inf) * (-0.5_f64).exp(),
        max_relative = 1e-8
    );
}

#[test]
fn too_few_signals_on_a_multi_signal_plant_are_typed_errors() {
    let p = Plant::from_toml_str(POLY, "mixer.toml").unwrap();
    let e = p
        .step_signals(&[1.0, 1.0], &[1.0], &[1.0], 1.0)
        .unwrap_err();
    assert!(
        matches!(
            e,
            PlantError::InputLength {
                expected: 2,
                got: 1,
                ..
            }
        ),
        "{e:?}"
    );
    let e = p
        .step_signals(&[1.0, 1.0], &[1.0, 1.0], &[1.0], 1.0)
        .unwrap_err();
    assert!(
        matches!(
            e,
            PlantError::InputLength {
                what: "disturbances",
                ..
            }
        ),
        "{e:?}"
    );
    let e = p
        .step_signals(&[1.0, 1.0], &[1.0, f64::NAN], &[1.0, 1.0], 1.0)
        .unwrap_err();
    assert!(matches!(e, PlantError::NonFiniteInput { .. }), "{e:?}");
}

fn lti(matrices: &str) -> String {
    format!(
        r#"name = "box"
schema = "stlc.plant"
version = 1
form = "lti"
[time]
unit = "s"
[[state]]
name = "x1"
unit = "degC"
[[state]]
name = "x2"
unit = "degC"
[[input]]
name = "u1"
unit = "kW"
[[input]]
name = "u2"
unit = "kW"
[disturbance]
name = "w"
unit = "degC"
[[output]]
name = "y1"
unit = "degC"
[[output]]
name = "y2"
unit = "degC"
[matrices]
{matrices}"#
    )
}

const GOOD: &str = "A = [[-0.02, 0.01], [0.005, -0.03]]\n\
                    B = [[0.1, 0.0], [0.02, 0.05]]\n\
                    E = [[0.01], [0.025]]\n\
                    C = [[1.0, 0.0], [0.3, 0.7]]\n\
                    D = [[0.0, 0.0], [0.0, 0.5]]\n";

#[test]
fn lti_plant_steps_like_the_exact_zero_order_hold() {
    let p = Plant::from_toml_str(&lti(GOOD), "box.toml").unwrap();
    let (x0, u, w, h) = ([15.0, 20.0], [3.0, 1.0], [5.0], 60.0);
    let s = p.step_signals(&x0, &u, &w, h).unwrap();
    // exp([[A, [B E]], [0, 0]] h) applied to (x0, u, w).
    let mut m = DMatrix::<f64>::zeros(5, 5);
    let a = [[-0.02, 0.01], [0.005, -0.03]];
    let be = [[0.1, 0.0, 0.01], [0.02, 0.05, 0.025]];
    for i in 0..2 {
        for j in 0..2 {
            m[(i, j)] = a[i][j] * h;
        }
        for j in 0..3 {
            m[(i, 2 + j)] = be[i][j] * h;
        }
    }
    let v = m.exp() * DVector::from_vec(vec![x0[0], x0[1], u[0], u[1], w[0]]);
    for i in 0..2 {
        assert_relative_eq!(s.x[i], v[i], max_relative = 1e-8);
    }
    let y = p.outputs_of(&s.x, &u);
    assert_relative_eq!(
        y[1],
        0.3 * s.x[0] + 0.7 * s.x[1] + 0.5 * 1.0,
        max_relative = 1e-14
    );
    // The feedthrough is constant over the step, so it shifts the extrema of y2 too.
    assert!(s.outputs_max[1] >= y[1] - 1e-12);
}

#[test]
fn lti_file_errors_name_the_matrix_and_the_line() {
    let cases = [
        ("missing matrices", lti("").replace("[matrices]\n", "")),
        (
            "wrong row count",
            lti(&GOOD.replace("B = [[0.1, 0.0], [0.02, 0.05]]", "B = [[0.1, 0.0]]")),
        ),
        (
            "wrong column count",
            lti(&GOOD.replace("[0.005, -0.03]", "[0.005]")),
        ),
        ("nan entry", lti(&GOOD.replace("0.025", "nan"))),
        (
            "missing key",
            lti(&GOOD.replace("C = [[1.0, 0.0], [0.3, 0.7]]\n", "")),
        ),
        (
            "equation in an lti file",
            lti(GOOD) + "[[equation]]\nstate = \"x1\"\nterms = []\n",
        ),
    ];
    let text: String = cases
        .iter()
        .map(|(name, file)| {
            let e = Plant::from_toml_str(file, "box.toml").unwrap_err();
            assert!(!e.is_io(), "{name}");
            format!("----- {name}\n{}\n", render(&e))
        })
        .collect();
    insta::assert_snapshot!(text);
}

#[test]
fn the_shipped_two_zone_plant_matches_its_linear_model() {
    let root = env!("CARGO_MANIFEST_DIR");
    let plant = Plant::load(&format!("{root}/plants/two-zones.toml")).unwrap();
    let model = stlc::LinearModel::load(format!("{root}/models/two_zones.toml")).unwrap();
    let (x, u, w) = (vec![16.0, 17.0], vec![3.0, 2.0], vec![-1.0]);
    let s = plant.step_signals(&x, &u, &w, model.period_s()).unwrap();
    let next = model.step(
        &DVector::from_vec(x),
        &DVector::from_vec(u),
        &DVector::from_vec(w),
    );
    // The model is the exact sampling; the plant is integrated to its default tolerance.
    for i in 0..2 {
        assert_relative_eq!(s.x[i], next[i], max_relative = 1e-8);
    }
}

const SERIES: &str = "t_s,t_out,w\n0,0,10\n3600,6,10\n7200,3,12\n";

#[test]
fn series_interpolates_linearly_and_samples_per_period() {
    let s = DisturbanceSeries::from_reader(SERIES.as_bytes(), "s.csv", &["w", "t_out"]).unwrap();
    assert_eq!(s.at(0.0).unwrap(), vec![10.0, 0.0]);
    assert_eq!(s.at(3600.0).unwrap(), vec![10.0, 6.0]);
    let mid = s.at(5400.0).unwrap();
    assert_relative_eq!(mid[0], 11.0);
    assert_relative_eq!(mid[1], 4.5);
    let rows = s.samples(1, 3, 1800.0).unwrap();
    assert_eq!(rows.len(), 3);
    assert_relative_eq!(rows[0][1], 3.0);
    assert_relative_eq!(rows[2][1], 4.5);
    // Outside the rows: an error, unless the ends are held.
    let e = s.at(7200.5).unwrap_err();
    assert!(matches!(e, SeriesError::OutOfRange { .. }), "{e:?}");
    assert!(s.at(-1.0).is_err());
    let held = s.with_extrapolation(Extrapolation::Hold);
    assert_eq!(held.at(1e6).unwrap(), vec![12.0, 3.0]);
    assert_eq!(held.at(-5.0).unwrap(), vec![10.0, 0.0]);
}

#[test]
fn a_series_given_per_sample_holds_short_columns_and_its_ends() {
    let names = ["w".to_owned(), "t_out".to_owned()];
    let columns = [vec![1.0, 2.0, 3.0], vec![5.0]];
    let s = DisturbanceSeries::per_sample(&names, &columns, 60.0, "scenario").unwrap();
    assert_eq!(s.at(0.0).unwrap(), vec![1.0, 5.0]);
    assert_eq!(s.at(120.0).unwrap(), vec![3.0, 5.0]);
    assert_relative_eq!(s.at(30.0).unwrap()[0], 1.5);
    assert_eq!(s.at(1e6).unwrap(), vec![3.0, 5.0]);
    let e = DisturbanceSeries::per_sample(&names, &columns[..1], 60.0, "scenario").unwrap_err();
    assert!(
        matches!(&e, SeriesError::MissingColumn { name, .. } if name == "t_out"),
        "{e:?}"
    );
    let e =
        DisturbanceSeries::per_sample(&names, &[vec![1.0], vec![]], 60.0, "scenario").unwrap_err();
    assert!(
        matches!(&e, SeriesError::Empty { path } if path == "t_out"),
        "{e:?}"
    );
    let e = DisturbanceSeries::per_sample(&names, &[vec![1.0, f64::NAN], vec![2.0]], 60.0, "s")
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "disturbance `w` is NaN at sample 1, not a finite number"
    );
}

#[test]
fn series_errors_name_the_file_line_and_column() {
    let read = |text: &str| {
        DisturbanceSeries::from_reader(text.as_bytes(), "weather.csv", &["t_out"]).unwrap_err()
    };
    let cases = [
        ("missing column", read("t_s,T\n0,1\n")),
        ("non-monotone time", read("t_s,t_out\n0,1\n600,2\n600,3\n")),
        ("decreasing time", read("t_s,t_out\n0,1\n600,2\n540,3\n")),
        ("nan", read("t_s,t_out\n0,1\n600,nan\n")),
        ("not a number", read("t_s,t_out\n0,1\n600,warm\n")),
        ("no rows", read("t_s,t_out\n")),
        ("ragged row", read("t_s,t_out\n0,1\n600\n")),
    ];
    for (name, e) in &cases {
        assert!(!e.is_io(), "{name}");
    }
    assert!(matches!(
        cases[1].1,
        SeriesError::NonMonotoneTime { line: 4, .. }
    ));
    assert!(
        matches!(&cases[3].1, SeriesError::NotANumber { line: 3, column, .. } if column == "t_out")
    );
    let text: String = cases
        .iter()
        .map(|(name, e)| format!("----- {name}\n{}\n", render(e)))
        .collect();
    insta::assert_snapshot!(text);
}

#[test]
fn series_io_errors_are_io() {
    let dir = std::env::temp_dir();
    for path in [dir.join("stlc-no-such-series.csv"), dir.clone()] {
        let e = DisturbanceSeries::load(&path, &["w"]).unwrap_err();
        assert!(e.is_io(), "{}: {e:?}", path.display());
    }
}
