//! The paper's step-4 infeasibility explained at the spec: the rendered diagnostic points at
//! `y >= 40 degC` in `phi1`, names 420 s and the miss, and gives the earliest feasible
//! `t_start` (computed by bisection); the same as JSON from `stlc mpc --format json`.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::panic)]

use miette::{GraphicalReportHandler, GraphicalTheme};
use stlc::check::{CheckOptions, check_source};
use stlc::diag::Diagnostics;
use stlc::experiment::explain::explain_first_infeasible;
use stlc::experiment::{Experiment, ExperimentConfig, setup};
use stlc::span::Source;

const WARM_WATER: &str = include_str!("../../specs/warm_water.stl");

fn handler() -> GraphicalReportHandler {
    GraphicalReportHandler::new_themed(GraphicalTheme::unicode_nocolor())
        .with_width(80)
        .with_links(false)
}

/// The paper's setup as `stlc mpc specs/warm_water.stl` runs it (K = 10 000 EDMD samples).
#[test]
fn the_papers_step_4_is_explained_at_phi1() {
    let source = Source::new("warm_water.stl", WARM_WATER);
    let opts = CheckOptions::default();
    let spec = check_source(&source, &opts).spec.unwrap();
    let config = ExperimentConfig::default();
    let plant = setup::load_plant(&config).unwrap();
    let predictor = setup::fit_default_koopman(&plant, &config).unwrap();
    let exp = Experiment::new(&spec, plant, predictor, config).unwrap();
    let outcome = exp.run(&[15.0; 6]).unwrap();
    let explained = explain_first_infeasible(&exp, &outcome, &source, &opts)
        .unwrap()
        .expect("step 4 of the paper's setup is infeasible");
    assert_eq!(explained.step, 4);
    let predicate = explained.predicate_at.unwrap();
    assert_eq!(
        &WARM_WATER[predicate.start as usize..predicate.end as usize],
        "y >= 40 degC"
    );
    let help = explained.help.clone().unwrap();
    assert!(help.contains("earliest `t_start`"), "{help}");
    let mut diags = Diagnostics::new();
    diags.error(explained);
    insta::assert_snapshot!(diags.render_with(&source, &handler()));
}

/// `stlc mpc --format json` prints the explanation in `stlc check`'s JSON shape.
#[test]
fn stlc_mpc_format_json_gives_the_explanation_as_check_does() {
    let dir = std::env::temp_dir().join(format!("stlc-mpc-explain-{}", std::process::id()));
    let cli = <stlc::cli::Cli as clap::Parser>::try_parse_from([
        "stlc",
        "mpc",
        concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl"),
        "--no-plots",
        "--format",
        "json",
        "--out",
        dir.to_str().unwrap(),
    ])
    .unwrap();
    let mut out = Vec::new();
    stlc::cli::run(&cli, &mut out).unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&out).unwrap();
    let diags = doc["diagnostics"].as_array().unwrap();
    assert_eq!(diags.len(), 1, "{doc}");
    let d = &diags[0];
    assert_eq!(d["code"], "stlc::mpc::infeasible_step");
    assert_eq!(d["severity"], "error");
    let offset = d["span"]["offset"].as_u64().unwrap() as usize;
    let length = d["span"]["length"].as_u64().unwrap() as usize;
    assert_eq!(&WARM_WATER[offset..offset + length], "y >= 40 degC");
    assert!(d["message"].as_str().unwrap().contains("420 s"), "{d}");
    assert!(d["help"].as_str().unwrap().contains("t_start"), "{d}");
    let _ = std::fs::remove_dir_all(&dir);
}
