//! EDMD, the predictor file, the linearized baseline and the koopman errors.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use nalgebra::{DMatrix, DVector};
use stlc::koopman::{
    self, DataSource, Dictionary, FitOptions, KoopmanError, Nominal, Predictor, Sampling,
    SignalNames, Transitions,
};
use stlc::plant::Plant;

fn plant() -> Plant {
    Plant::preset("reconstructed").unwrap()
}

/// Transitions of the exactly linear system `x+ = A x + b_u u + b_d w`.
fn linear_data(
    a: &DMatrix<f64>,
    bu: &DVector<f64>,
    bd: &DVector<f64>,
    k: usize,
) -> Transitions<'static> {
    let n = a.nrows();
    let mut state = 1u64;
    let mut next = || {
        // A small LCG: the test needs spread, not quality.
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let mut data = Transitions::new(SignalNames::of(&plant()));
    for _ in 0..k {
        let x = DVector::from_iterator(n, (0..n).map(|_| 10.0 + 30.0 * next()));
        let u = 26.5 * next();
        let w = 5.0 + 10.0 * next();
        let x1 = a * &x + bu * u + bd * w;
        let episode = data.len();
        data.push(x.as_slice(), [u], [w], x1.as_slice(), episode)
            .unwrap();
    }
    data
}

#[test]
fn edmd_recovers_an_exactly_linear_system() {
    let p = plant();
    let n = 6;
    let a = DMatrix::from_fn(n, n, |i, j| {
        if i == j {
            0.9
        } else {
            0.01 * (i as f64 - j as f64)
        }
    });
    let bu = DVector::from_fn(n, |i, _| 0.1 * (i as f64 + 1.0));
    let bd = DVector::from_fn(n, |i, _| 0.02 * (n - i) as f64);
    let data = linear_data(&a, &bu, &bd, 500);
    let pred = koopman::fit_edmd(&p, &Dictionary::identity(n), &data, 60.0).unwrap();
    assert!((pred.a() - &a).amax() < 1e-9, "{}", (pred.a() - &a).amax());
    assert!((pred.b().column(0) - &bu).amax() < 1e-9);
    assert!((pred.e().column(0) - &bd).amax() < 1e-9);
    assert!((&pred.c() - DMatrix::<f64>::identity(n, n)).amax() < 1e-9);
}

#[test]
fn paper_dictionary_has_sixteen_observables() {
    let d = Dictionary::paper();
    let names: Vec<String> = (1..=6).map(|i| format!("x{i}")).collect();
    assert_eq!(d.len(), 16);
    assert_eq!(
        d.names(&names).join(" "),
        "x1 x2 x3 x4 x5 x6 x3^2 x4^2 x5^2 x3^2*x4 x3*x4^2 x4^2*x5 x4*x5^2 x3^3 x4^3 x5^3"
    );
    assert_eq!(Dictionary::up_to_degree(6, 2).len(), 27);
    assert_eq!(Dictionary::up_to_degree(6, 3).len(), 83);
    let parsed = Dictionary::parse("x1\nx3^2 * x4 # comment\n\nx5^3\n", "d.txt", &names).unwrap();
    assert_eq!(
        parsed.observables,
        vec![
            vec![1, 0, 0, 0, 0, 0],
            vec![0, 0, 2, 1, 0, 0],
            vec![0, 0, 0, 0, 3, 0]
        ]
    );
    assert!(matches!(
        Dictionary::parse("x1\nx9^2\n", "d.txt", &names),
        Err(KoopmanError::DictionaryState { line: 2, ref name, .. }) if name == "x9"
    ));
    assert!(matches!(
        Dictionary::parse("x1\nx1\n", "d.txt", &names),
        Err(KoopmanError::DictionaryInvalid { .. })
    ));
    // A power `powi` cannot take (it would wrap to a negative `i32`).
    assert!(matches!(
        Dictionary::parse("x1\nx3^4294967295\n", "d.txt", &names),
        Err(KoopmanError::DictionaryInvalid { problem }) if problem.contains("power 4294967295")
    ));
    assert!(matches!(
        Dictionary::from_spec("degree:9", &names),
        Err(KoopmanError::DictionarySpec { .. })
    ));
}

fn small_fit() -> Predictor {
    let p = plant();
    let s = Sampling::paper(400, 7);
    koopman::fit(
        &p,
        &FitOptions {
            dictionary: Dictionary::paper(),
            data: DataSource::Generate(s.clone()),
            validation: Some((s, 99)),
            holdout: None,
            ridge: None,
        },
    )
    .unwrap()
}

#[test]
fn fit_reports_conditioning_and_validation() {
    let pred = small_fit();
    let dyn_cond = pred.fit.dynamics.as_ref().unwrap();
    assert_eq!(dyn_cond.rows, 18);
    assert_eq!(dyn_cond.rank, 18);
    assert!(dyn_cond.condition_raw > dyn_cond.condition_scaled);
    assert!(pred.fit.constant_disturbance);
    let v = pred.fit.validation.as_ref().unwrap();
    assert!(v.one_step_rms.is_finite() && v.one_step_rms < 1.0, "{v:?}");
    assert!(v.horizon_rms.is_finite());
}

#[test]
fn predictor_json_round_trips() {
    let pred = small_fit();
    let text = pred.to_json().unwrap();
    let back = Predictor::from_json(&text, "p.json").unwrap();
    assert_eq!(back, pred);
    assert!(matches!(
        Predictor::from_json(&text.replace("\"version\": 1", "\"version\": 9"), "p.json"),
        Err(KoopmanError::Schema { version: 9, .. })
    ));
    assert!(matches!(
        Predictor::from_json("{", "p.json"),
        Err(KoopmanError::Json { .. })
    ));
    let z = back.lift(&[15.0; 6]).unwrap();
    assert_eq!(z.len(), 16);
    assert!((back.outputs_of(&z)[0] - 15.0).abs() < 1e-6);
    assert!(matches!(
        back.lift(&[15.0; 5]),
        Err(KoopmanError::StateLength { .. })
    ));
}

#[test]
fn linearized_baseline_has_the_equilibrium_as_fixed_point() {
    let p = plant();
    let pred = koopman::fit_linearized(&p, Nominal::Output(40.0), 10.0, 60.0, None).unwrap();
    let op = pred.fit.operating_point.clone().unwrap();
    assert!((op.y - 40.0).abs() < 1e-8);
    assert!(op.u > 21.2 && op.u < 26.5);
    let z = pred.lift(&op.x).unwrap();
    let next = pred.step(&z, &[op.u], &[op.w]).unwrap();
    assert!((next - &z).amax() < 1e-9);
    // Affine ZOH: from the equilibrium, a step in u moves the state like the plant does to
    // first order.
    let du = 0.5;
    let lin = pred.states_of(&pred.step(&z, &[op.u + du], &[op.w]).unwrap());
    let true_next = p
        .step_signals(&op.x, &[op.u + du], &[op.w], 60.0)
        .unwrap()
        .x;
    for (a, b) in lin.iter().zip(&true_next) {
        assert!((a - b).abs() < 1e-3, "{a} vs {b}");
    }
}

fn csv(text: &str) -> Result<Transitions<'static>, KoopmanError> {
    koopman::read_csv_from(text.as_bytes(), "data.csv", &plant(), 10.0)
}

const HEADER: &str = "x1_0,x2_0,x3_0,x4_0,x5_0,x6_0,u,x1_1,x2_1,x3_1,x4_1,x5_1,x6_1";

#[test]
fn data_files_are_checked() {
    let row = "15,15,15,15,15,15,26.5,22,21,20,19,18,17";
    let ok = csv(&format!("{HEADER}\n{row}\n{row}\n")).unwrap();
    assert_eq!(ok.len(), 2);
    assert_eq!(ok.w.to_rows(), vec![vec![10.0], vec![10.0]]);
    let with_w = csv(&format!("{HEADER},w\n{row},12\n")).unwrap();
    assert_eq!(with_w.w.to_rows(), vec![vec![12.0]]);
    assert!(matches!(
        csv(&format!("a,b\n{row}\n")),
        Err(KoopmanError::CsvHeader { .. })
    ));
    assert!(matches!(
        csv(&format!("{HEADER}\n{row}\n15,15\n")),
        Err(KoopmanError::CsvColumns {
            line: 3,
            expected: 13,
            got: 2,
            ..
        })
    ));
    assert!(matches!(
        csv(&format!("{HEADER}\n{}\n", row.replace("26.5", "NaN"))),
        Err(KoopmanError::NonFinite { line: 2, ref column, .. }) if column == "u"
    ));
    assert!(matches!(
        csv(&format!("{HEADER}\n{}\n", row.replace("26.5", "hot"))),
        Err(KoopmanError::CsvValue { .. })
    ));
}

#[test]
fn singular_data_is_rejected() {
    let p = plant();
    // Every transition the same: rank 1.
    let row = "15,15,15,15,15,15,26.5,22,21,20,19,18,17\n";
    let data = csv(&format!("{HEADER}\n{}", row.repeat(40))).unwrap();
    let err = koopman::fit_edmd(&p, &Dictionary::paper(), &data, 60.0).unwrap_err();
    assert!(matches!(err, KoopmanError::RankDeficient { .. }), "{err:?}");
    let few = csv(&format!("{HEADER}\n{}", row.repeat(3))).unwrap();
    assert!(matches!(
        koopman::fit_edmd(&p, &Dictionary::paper(), &few, 60.0),
        Err(KoopmanError::TooFewSamples { got: 3, need: 18 })
    ));
}

#[test]
fn unreachable_operating_point_is_reported() {
    // table-a pins the output to the ambient: no input gives 40 degC.
    let p = Plant::preset("table-a").unwrap();
    let err = koopman::fit_linearized(&p, Nominal::Output(40.0), 10.0, 60.0, None).unwrap_err();
    assert!(
        matches!(err, KoopmanError::OperatingPoint { .. }),
        "{err:?}"
    );
    // A given nominal input works.
    let pred = koopman::fit_linearized(&p, Nominal::Input(26.5), 10.0, 60.0, None).unwrap();
    assert!((pred.fit.operating_point.unwrap().y - 10.004).abs() < 1e-3);
}
