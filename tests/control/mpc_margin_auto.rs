//! Margins from data: a fit's held-out validation stores per-depth error quantiles, the
//! predictor file keeps them, and `--margin auto` tightens each predicted sample by the
//! quantile at its depth (a plan then clears `y >= 40 degC` by that much).
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::panic)]

use stlc::check::CheckOptions;
use stlc::experiment::config::PredictorSettings;
use stlc::experiment::{ExperimentConfig, ExperimentError, setup};
use stlc::koopman::{Predictor, VALIDATION_HORIZON};
use stlc::mpc::StepStatus;
use stlc::{Measurement, Mpc};

fn config(auto: bool) -> ExperimentConfig {
    let mut c = ExperimentConfig {
        predictor: PredictorSettings {
            samples: 2000,
            ..PredictorSettings::default()
        },
        ..ExperimentConfig::default()
    };
    c.mpc.margin_auto = auto;
    c
}

fn fit(auto: bool) -> Predictor {
    let c = config(auto);
    setup::fit_default_koopman(&setup::load_plant(&c).unwrap(), &c).unwrap()
}

#[test]
fn validation_stores_one_quantile_per_depth_and_the_file_keeps_them() {
    let p = fit(true);
    let v = p.fit.validation.clone().unwrap();
    assert_eq!(v.error_quantile, Some(0.95));
    assert_eq!(v.error_quantiles.len(), VALIDATION_HORIZON);
    assert!(v.error_quantiles.iter().all(|q| q.is_finite() && *q > 0.0));
    // A 95 % quantile of |e| lies between its rms-free bounds: at most the largest error.
    assert!(v.error_quantiles[0] <= v.one_step_max);
    assert!(v.error_quantiles[VALIDATION_HORIZON - 1] <= v.horizon_max);
    let path = std::env::temp_dir().join(format!("stlc-margin-auto-{}.json", std::process::id()));
    p.save(&path).unwrap();
    let back = Predictor::load(&path).unwrap();
    assert_eq!(
        back.fit.validation.unwrap().error_quantiles,
        v.error_quantiles
    );
    let _ = std::fs::remove_file(&path);
}

#[test]
fn margin_auto_needs_the_quantiles() {
    let mut c = config(true);
    let err = setup::resolve_margin(&mut c, &fit(false)).unwrap_err();
    assert!(matches!(err, ExperimentError::NoErrorQuantiles), "{err:?}");
}

/// With the quantiles as per-depth margins, a feasible step's plan keeps every predicted
/// sample of `phi1`'s window at least the quantile of its depth above 40 degC.
#[test]
fn margin_auto_tightens_each_predicted_sample_by_its_depths_quantile() {
    let predictor = fit(true);
    let mut c = config(true);
    setup::resolve_margin(&mut c, &predictor).unwrap();
    let q = c.mpc.settings.margin_per_depth.clone();
    assert_eq!(q.len(), VALIDATION_HORIZON);
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl");
    let spec = stlc::check_file(path, &CheckOptions::default()).unwrap();
    let settings = c.mpc_settings(&spec);
    assert_eq!(settings.margin_per_depth, q);
    // From 38 degC the paper's step 0 is feasible; t_start = 420 s is sample 7.
    let mut mpc = Mpc::new(&spec, predictor, settings).unwrap();
    let d = mpc
        .plan(0, &Measurement::constant(vec![38.0; 6], &[10.0], 10))
        .unwrap();
    assert_eq!(d.status, StepStatus::Optimal);
    let y = d.prediction("y").unwrap();
    for depth in 7..=10 {
        assert!(
            y[depth] >= 40.0 + q[depth - 1] - 1e-6,
            "depth {depth}: {} < 40 + {}",
            y[depth],
            q[depth - 1]
        );
    }
    // And the tightening is what binds somewhere: without it the optimum sits lower.
    let mut plain = Mpc::new(&spec, fit(false), config(false).mpc_settings(&spec)).unwrap();
    let d0 = plain
        .plan(0, &Measurement::constant(vec![38.0; 6], &[10.0], 10))
        .unwrap();
    let y0 = d0.prediction("y").unwrap();
    assert!((7..=10).any(|i| y0[i] < 40.0 + q[i - 1]), "{y0:?}");
}
