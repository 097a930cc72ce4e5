//! The controller core from a user's loop: `Mpc::plan` per sample on the paper's setup gives
//! the inputs `stlc mpc` applies (bit for bit); the history rules (consecutive samples,
//! vector lengths) are typed errors; open-ended controllers.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::panic)]

use std::path::PathBuf;

use stlc::check::CheckOptions;
use stlc::experiment::{ExperimentConfig, setup};
use stlc::mpc::{CostSettings, InputLimit, MpcError, StepStatus};
use stlc::{Measurement, Mpc, MpcSettings, Plant};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlc-mpc-core-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn warm_water() -> stlc::hir::Spec {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl");
    stlc::check_file(path, &CheckOptions::default()).unwrap()
}

/// The paper's controller settings, written as a user would.
fn paper_settings() -> MpcSettings {
    MpcSettings {
        horizon: 10,
        end_s: Some(1200.0),
        cost: CostSettings::quadratic(&[("y", 1.0, 40.0)], &[("u", 10.0)]),
        input_limits: vec![InputLimit {
            input: "u".to_owned(),
            lo: 0.0,
            hi: 26.5,
        }],
        ..MpcSettings::default()
    }
}

/// The user's loop (compile once; every sample: measure, plan, actuate, simulate) applies
/// exactly the inputs `stlc mpc` writes to its trace: the same predictor (the default
/// in-process Koopman fit, K = 10 000), the same plant, the same solver path. Compared as
/// shortest round-trip decimal strings, i.e. bit for bit.
#[test]
fn plan_per_sample_equals_stlc_mpc_on_the_paper_setup() {
    let dir = scratch("equal");
    let cli = <stlc::cli::Cli as clap::Parser>::try_parse_from([
        "stlc",
        "mpc",
        concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl"),
        "--no-plots",
        "--out",
        dir.to_str().unwrap(),
    ])
    .unwrap();
    stlc::cli::run(&cli, &mut Vec::new()).unwrap();
    let mut reader = csv::Reader::from_path(dir.join("trace.csv")).unwrap();
    let header = reader.headers().unwrap().clone();
    let u_col = header.iter().position(|h| h == "u").unwrap();
    let status_col = header.iter().position(|h| h == "status").unwrap();
    let cli_rows: Vec<(String, String)> = reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            (r[u_col].to_owned(), r[status_col].to_owned())
        })
        .collect();

    let spec = warm_water();
    let config = ExperimentConfig::default();
    let plant = Plant::load("reconstructed").unwrap();
    let predictor = setup::fit_default_koopman(&plant, &config).unwrap();
    let mut mpc = Mpc::new(&spec, &predictor, paper_settings()).unwrap();
    let mut x = vec![15.0; 6];
    let mut softened = Vec::new();
    for k in 0..20u32 {
        let decision = mpc
            .plan(k, &Measurement::constant(x.clone(), &[10.0], 10))
            .unwrap();
        let u = decision.inputs().unwrap()[0];
        if matches!(decision.status, StepStatus::Softened { .. }) {
            softened.push(k);
        }
        let (cli_u, cli_status) = &cli_rows[k as usize];
        assert_eq!(&format!("{u}"), cli_u, "input at step {k}");
        assert_eq!(decision.status.label(), cli_status, "status at step {k}");
        x = plant.step_signals(&x, &[u], &[10.0], 60.0).unwrap().x;
    }
    assert_eq!(cli_rows.len(), 21);
    assert_eq!(softened, vec![4, 5, 6]);
}

fn paper_controller() -> (Mpc, Plant) {
    let spec = warm_water();
    let plant = Plant::load("reconstructed").unwrap();
    let config = ExperimentConfig {
        predictor: stlc::experiment::config::PredictorSettings {
            samples: 2000,
            ..Default::default()
        },
        ..ExperimentConfig::default()
    };
    let predictor = setup::fit_linearized(&plant, &config, 60.0).unwrap();
    (Mpc::new(&spec, predictor, paper_settings()).unwrap(), plant)
}

#[test]
fn samples_must_be_consecutive_and_vectors_sized() {
    let (mut mpc, _) = paper_controller();
    let m = Measurement::constant(vec![15.0; 6], &[10.0], 10);
    let err = mpc.plan(1, &m).unwrap_err();
    assert!(
        matches!(
            err,
            MpcError::SampleOrder {
                expected: 0,
                found: 1
            }
        ),
        "{err:?}"
    );
    let short = Measurement::constant(vec![15.0; 5], &[10.0], 10);
    let err = mpc.plan(0, &short).unwrap_err();
    assert!(
        matches!(
            err,
            MpcError::Length {
                expected: 6,
                found: 5,
                ..
            }
        ),
        "{err:?}"
    );
    let no_forecast = Measurement::constant(vec![15.0; 6], &[], 10);
    assert!(matches!(
        mpc.plan(0, &no_forecast).unwrap_err(),
        MpcError::Length {
            expected: 1,
            found: 0,
            ..
        }
    ));
    let short_forecast = Measurement::constant(vec![15.0; 6], &[10.0], 9);
    assert!(matches!(
        mpc.plan(0, &short_forecast).unwrap_err(),
        MpcError::Length {
            expected: 10,
            found: 9,
            ..
        }
    ));
    let nan = Measurement::constant(vec![f64::NAN; 6], &[10.0], 10);
    assert!(matches!(
        mpc.plan(0, &nan).unwrap_err(),
        MpcError::NonFinite { index: 0, .. }
    ));
    // After the errors the controller still expects sample 0, and plans it.
    assert_eq!(mpc.next_sample(), 0);
    let d = mpc.plan(0, &m).unwrap();
    assert!(d.inputs().is_some());
    assert_eq!(d.prediction("y").unwrap().len(), 11);
    let err = mpc.plan(0, &m).unwrap_err();
    assert!(
        matches!(
            err,
            MpcError::SampleOrder {
                expected: 1,
                found: 0
            }
        ),
        "{err:?}"
    );
    assert_eq!(
        miette::Diagnostic::code(&err).unwrap().to_string(),
        "stlc::mpc::sample_order"
    );
}

#[test]
fn a_spec_with_end_needs_an_end_time() {
    let spec = warm_water();
    let plant = Plant::load("reconstructed").unwrap();
    let predictor = setup::fit_linearized(&plant, &ExperimentConfig::default(), 60.0).unwrap();
    let settings = MpcSettings {
        end_s: None,
        ..paper_settings()
    };
    let err = Mpc::new(&spec, &predictor, settings).unwrap_err();
    let MpcError::EndRequired { requirement, .. } = &err else {
        panic!("{err:?}");
    };
    assert_eq!(requirement, "phi1");
}

/// Open-ended: a spec without `end` is enforced at every sample over its window; the
/// controller plans as long as it is called (here past where an `end` of 1200 s would stop).
#[test]
fn open_ended_controller_enforces_the_window_at_every_sample() {
    let text = "period 60 s;\ninput u : kW in [0, 26.5];\noutput y : degC in [0, 100];\n\
                disturbance w : degC;\nspec warm = always[0 s, 300 s] (y >= 20 degC);\n";
    let src = stlc::span::Source::new("open.stl", text);
    let spec = stlc::check::check_source(&src, &CheckOptions::default())
        .spec
        .unwrap();
    let plant = Plant::load("reconstructed").unwrap();
    let predictor = setup::fit_linearized(&plant, &ExperimentConfig::default(), 60.0).unwrap();
    let settings = MpcSettings {
        end_s: None,
        policy: stlc::mpc::InfeasibilityPolicy::Stop,
        ..paper_settings()
    };
    let mut mpc = Mpc::new(&spec, &predictor, settings).unwrap();
    assert_eq!(mpc.end_sample(), None);
    let mut x = vec![30.0; 6];
    for k in 0..25u32 {
        let d = mpc
            .plan(k, &Measurement::constant(x.clone(), &[10.0], 10))
            .unwrap();
        assert_eq!(d.status, StepStatus::Optimal, "step {k}");
        // The window [k, k + 5] is required at step k: every predicted sample in it is >= 20.
        let y = d.prediction("y").unwrap();
        for (i, v) in y.iter().enumerate().take(6).skip(1) {
            assert!(*v >= 20.0 - 1e-6, "step {k}, offset {i}: {v}");
        }
        let u = d.inputs().unwrap()[0];
        x = plant.step_signals(&x, &[u], &[10.0], 60.0).unwrap().x;
        assert!(plant.outputs_of_state(&x)[0] >= 20.0 - 0.05, "step {k}");
    }
}

/// A horizon or a run too long to build in bounded memory is refused with the limit's name
/// (`stlc::mpc::too_large`), before anything is allocated for it.
#[test]
fn a_horizon_or_an_end_beyond_the_limits_is_refused() {
    let plant = Plant::preset("reconstructed").unwrap();
    let predictor = setup::fit_linearized(&plant, &ExperimentConfig::default(), 60.0).unwrap();
    let spec = warm_water();
    for (settings, key) in [
        (
            MpcSettings {
                horizon: stlc::mpc::MAX_HORIZON + 1,
                ..paper_settings()
            },
            "mpc.horizon",
        ),
        (
            MpcSettings {
                end_s: Some(6e8),
                ..paper_settings()
            },
            "mpc.end_s",
        ),
    ] {
        match Mpc::new(&spec, predictor.clone(), settings) {
            Err(MpcError::TooLarge { key: k, .. }) => assert_eq!(k, key),
            other => panic!("{key}: {other:?}"),
        }
    }
    // At the limit itself a run is built.
    let at_limit = MpcSettings {
        end_s: Some(60.0 * f64::from(stlc::mpc::MAX_END_SAMPLES)),
        ..paper_settings()
    };
    assert!(Mpc::new(&spec, predictor, at_limit).is_ok());
}
