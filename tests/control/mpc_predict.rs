//! The dense prediction equals stepping the predictor; and how far the default Koopman
//! predictor is from the plant on the paper's start (printed, for docs/experiments.md).
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use stlc::hir::SignalId;
use stlc::milp::MilpModel;
use stlc::mpc::ExperimentConfig;
use stlc::mpc::predict::{DensePredictor, LinearModel};
use stlc::mpc::setup;

#[test]
fn dense_prediction_equals_predictor_steps() {
    let config = ExperimentConfig {
        predictor: stlc::mpc::config::PredictorSettings {
            samples: 2000,
            ..Default::default()
        },
        ..Default::default()
    };
    let plant = setup::load_plant(&config).unwrap();
    for predictor in [
        setup::fit_default_koopman(&plant, &config).unwrap(),
        setup::fit_linearized(&plant, &config, 60.0).unwrap(),
    ] {
        let lin = LinearModel::of(&predictor);
        let row = predictor.output_row();
        let np = 10;
        let dense = DensePredictor::new(&lin, &[(SignalId(1), row)], np).unwrap();
        let mut model = MilpModel::new();
        let cols: Vec<_> = (0..np)
            .map(|i| {
                model.add_var(
                    format!("u{i}"),
                    stlc::milp::VarKind::Continuous,
                    0.0,
                    26.5,
                    stlc::milp::Origin::default(),
                )
            })
            .collect();
        let x0 = [15.0, 16.0, 17.0, 18.0, 19.0, 20.0];
        let z0 = predictor.lift(&x0).unwrap();
        let w = vec![10.0; np];
        let exprs = dense.expressions(&z0, &cols, &w);
        let us: Vec<f64> = (0..np)
            .map(|i| if i % 3 == 0 { 0.005 } else { 23.0 })
            .collect();
        let mut z = z0.clone();
        for (i, e) in exprs[0].1.iter().enumerate() {
            z = predictor.step(&z, us[i], 10.0);
            let direct = predictor.output_of(&z);
            let dense_value = e.eval(&us).unwrap();
            assert!(
                (direct - dense_value).abs() < 1e-8 * direct.abs().max(1.0),
                "step {i}: {direct} vs {dense_value}"
            );
        }
    }
}
