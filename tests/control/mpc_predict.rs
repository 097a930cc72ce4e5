//! The one dense predictor equals stepping the model: for the Koopman predictor and the
//! linearized baseline (both `LinearModel`s behind a lifting), and for a random MIMO model.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use nalgebra::{DMatrix, DVector};
use stlc::experiment::ExperimentConfig;
use stlc::experiment::setup;
use stlc::hir::SignalId;
use stlc::milp::MilpModel;
use stlc::model::{LinearModel, Matrices, ModelSignals, Quantity};
use stlc::mpc::{DensePredictor, PredictorRow, add_input_columns};

fn columns(model: &mut MilpModel, inputs: usize, np: usize) -> Vec<Vec<stlc::milp::VarId>> {
    (0..inputs)
        .map(|j| {
            add_input_columns(
                model,
                &format!("u{j}"),
                SignalId(u32::try_from(j).unwrap()),
                0,
                np,
                (-30.0, 30.0),
                Default::default(),
            )
        })
        .collect()
}

#[test]
fn dense_prediction_equals_predictor_steps() {
    let config = ExperimentConfig {
        predictor: stlc::experiment::config::PredictorSettings {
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
        let row = PredictorRow {
            c: predictor.output_rows()[0].clone(),
            d: vec![0.0],
            g: 0.0,
        };
        let np = 10;
        let dense = DensePredictor::new(predictor.model(), &[0], &[row], np);
        let mut model = MilpModel::new();
        let cols = columns(&mut model, 1, np);
        let x0 = [15.0, 16.0, 17.0, 18.0, 19.0, 20.0];
        let z0 = predictor.lift(&x0).unwrap();
        let w = vec![vec![10.0; np]];
        let exprs = dense.expressions(&z0, &cols, &w);
        let us: Vec<f64> = (0..np)
            .map(|i| if i % 3 == 0 { 0.005 } else { 23.0 })
            .collect();
        let mut z = z0.clone();
        for (i, e) in exprs[0].iter().enumerate() {
            z = predictor.step(&z, &[us[i]], &[10.0]).unwrap();
            let direct = predictor.outputs_of(&z)[0];
            let dense_value = e.eval(&us).unwrap();
            assert!(
                (direct - dense_value).abs() < 1e-8 * direct.abs().max(1.0),
                "step {i}: {direct} vs {dense_value}"
            );
        }
    }
}

/// Two inputs, two disturbances, three states, two outputs with feedthrough and offsets.
#[test]
fn dense_prediction_equals_simulation_for_a_mimo_model() {
    let q = |n: &str, k: usize| -> Vec<Quantity> {
        (0..k)
            .map(|i| Quantity::new(format!("{n}{i}"), ""))
            .collect()
    };
    let m = Matrices {
        a: DMatrix::from_row_slice(3, 3, &[0.8, 0.1, 0.0, 0.0, 0.7, 0.2, 0.1, 0.0, 0.6]),
        b: DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.5, 0.5, 0.0, 1.0]),
        e: DMatrix::from_row_slice(3, 2, &[0.1, 0.0, 0.0, 0.2, 0.1, 0.1]),
        f: DVector::from_column_slice(&[0.3, -0.1, 0.0]),
        c: DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 1.0, 0.0, 2.0, 0.0]),
        d: DMatrix::from_row_slice(2, 2, &[0.0, 0.4, 0.0, 0.0]),
        g: DVector::from_column_slice(&[1.0, -2.0]),
    };
    let model = LinearModel::new(
        1.0,
        ModelSignals {
            inputs: q("u", 2),
            states: q("x", 3),
            outputs: q("y", 2),
            disturbances: q("w", 2),
        },
        m.clone(),
    )
    .unwrap();
    let rows: Vec<PredictorRow> = (0..2)
        .map(|o| PredictorRow {
            c: m.c.row(o).transpose(),
            d: vec![m.d[(o, 0)], m.d[(o, 1)]],
            g: m.g[o],
        })
        .collect();
    let np = 6;
    let dense = DensePredictor::new(&model, &[0, 1], &rows, np);
    let mut milp = MilpModel::new();
    let cols = columns(&mut milp, 2, np);
    let x0 = DVector::from_column_slice(&[1.0, -2.0, 0.5]);
    let w: Vec<Vec<f64>> = vec![
        (0..np).map(|i| i as f64).collect(),
        (0..np).map(|i| 1.0 - i as f64).collect(),
    ];
    let exprs = dense.expressions(&x0, &cols, &w);
    // Column values: u0 at offsets 0..np first, then u1.
    let values: Vec<f64> = (0..2 * np).map(|i| (i as f64 * 0.7).sin()).collect();
    let u_at = |j: usize| DVector::from_column_slice(&[values[j], values[np + j]]);
    let mut x = x0.clone();
    for i in 0..np {
        x = model.step(
            &x,
            &u_at(i),
            &DVector::from_column_slice(&[w[0][i], w[1][i]]),
        );
        // The output at offset i + 1 feels the input of that sample (the last one held).
        let y = model.output(&x, &u_at((i + 1).min(np - 1)));
        for o in 0..2 {
            let dense_value = exprs[o][i].eval(&values).unwrap();
            assert!(
                (y[o] - dense_value).abs() < 1e-12,
                "offset {}, output {o}: {} vs {dense_value}",
                i + 1,
                y[o]
            );
        }
    }
}
