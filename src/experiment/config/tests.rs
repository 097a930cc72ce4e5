//! The config's `[mpc]` table: the shorthand and the per-signal form, their conflicts, the
//! spans of its errors, and the round trip through TOML and JSON.

use super::*;
use crate::check::CheckOptions;
use crate::mpc::CostSettings;

const SPEC: &str = "period 60 s;\ninput u : kW in [0, 26.5];\noutput y : degC in [0, 100];\n\
                    spec phi = always[0 s, 120 s] (y >= 1 degC);\n";

fn spec() -> Spec {
    crate::check_str("s.stl", SPEC, &CheckOptions::default()).unwrap_or_else(|e| panic!("{e:?}"))
}

fn parse_error(text: &str) -> (String, Option<usize>) {
    match ExperimentConfig::from_toml(text) {
        Err(ExperimentError::ConfigParse { error, .. }) => (error.to_string(), error.line()),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn empty_text_is_the_paper() {
    let c = ExperimentConfig::from_toml("").unwrap();
    assert_eq!(c, ExperimentConfig::default());
    assert_eq!(c.mpc.settings.horizon, 10);
    assert_eq!(c.mpc.settings.end_s, Some(PAPER_END_S));
    assert_eq!(c.plant.x0_or_paper().resolve(6).unwrap(), vec![15.0; 6]);
}

#[test]
fn round_trip() {
    let c = ExperimentConfig::default();
    assert_eq!(ExperimentConfig::from_toml(&c.to_toml()).unwrap(), c);
    let text = "[mpc]\nq = 2.0\nr = 3.0\nreference = 41.0\nu_max = 20.0\ncost = \"l1\"\n\
                exact_tolerance = 1e-5\nrates = { u = 0.5 }\nmax_moves = { u = 2.0 }\n\
                margin_auto = true\nreferences = \"refs.csv\"\n";
    let c = ExperimentConfig::from_toml(text).unwrap();
    assert_eq!(ExperimentConfig::from_toml(&c.to_toml()).unwrap(), c);
    let json = serde_json::to_string(&c).unwrap();
    assert_eq!(serde_json::from_str::<ExperimentConfig>(&json).unwrap(), c);
    // Resolved on a spec, the printed table is the per-signal form, and reads back as it.
    let spec = spec();
    let resolved = c.resolved(&c.mpc_settings(&spec));
    let back = ExperimentConfig::from_toml(&resolved.to_toml()).unwrap();
    assert_eq!(back.mpc_settings(&spec), c.mpc_settings(&spec));
    assert!(
        !resolved.to_toml().contains("q = "),
        "{}",
        resolved.to_toml()
    );
}

#[test]
fn the_shorthand_expands_to_the_per_signal_form() {
    let spec = spec();
    let short = ExperimentConfig::from_toml(
        "[mpc]\nq = 2.0\nr = 3.0\nreference = 41.0\nu_max = 20.0\ncost = \"l1\"\n\
         exact_tolerance = 1e-5\nrates = { u = 0.5 }\nmax_moves = { u = 2.0 }\n",
    )
    .unwrap();
    let long = ExperimentConfig::from_toml(
        "[mpc]\ninput_limits = [{ input = \"u\", lo = 0.0, hi = 20.0 }]\n\
         rate_limits = [{ input = \"u\", max = 2.0 }]\n\
         [mpc.cost]\nkind = \"l1\"\nexact_tolerance = 1e-5\n\
         outputs = [{ signal = \"y\", weight = 2.0, reference = 41.0 }]\n\
         inputs = [{ input = \"u\", weight = 3.0 }]\nrates = [{ input = \"u\", weight = 0.5 }]\n",
    )
    .unwrap();
    assert_eq!(short.mpc_settings(&spec), long.mpc_settings(&spec));
    assert_eq!(
        short.user_model_settings(&spec),
        long.user_model_settings(&spec)
    );
    // The paper's defaults fill only the terms the file leaves out.
    let paper = ExperimentConfig::default().mpc_settings(&spec);
    assert_eq!(
        paper.cost,
        CostSettings::quadratic(&[("y", PAPER_Q, PAPER_REFERENCE)], &[("u", PAPER_R)])
    );
    assert!(
        ExperimentConfig::default()
            .user_model_settings(&spec)
            .cost
            .outputs
            .is_empty()
    );
}

#[test]
fn a_shorthand_key_beside_its_long_form_is_refused_at_one_of_them() {
    for (text, lines, keys) in [
        (
            "[mpc]\nq = 1.0\n[mpc.cost]\noutputs = []\n",
            [2, 4],
            "`mpc.q` and `mpc.cost.outputs`",
        ),
        (
            "[mpc]\ninput_limits = []\nu_max = 3.0\n",
            [2, 3],
            "`mpc.u_max` and `mpc.input_limits`",
        ),
        (
            "[mpc]\nr = 1.0\ncost = { inputs = [] }\n",
            [2, 3],
            "`mpc.r` and `mpc.cost.inputs`",
        ),
        (
            "[mpc]\nrates = { u = 1.0 }\ncost.rates = []\n",
            [2, 3],
            "`mpc.rates` and `mpc.cost.rates`",
        ),
    ] {
        // At the key of the two that the parser hands over second (not always the later line).
        let (message, at) = parse_error(text);
        assert!(message.contains(keys), "{text}: {message}");
        assert!(at.is_some_and(|l| lines.contains(&l)), "{text}: {message}");
    }
}

#[test]
fn errors_name_the_line_and_the_key() {
    let (message, line) = parse_error("[mpc]\nhorizon = 3\nhorizn = 5\n");
    assert!(message.contains("unknown field `horizn`"), "{message}");
    assert_eq!(line, Some(3));
    let (message, line) = parse_error("[mpc]\n\nq = \"big\"\n");
    assert!(message.contains("invalid type"), "{message}");
    assert_eq!(line, Some(3));
    let (message, line) = parse_error("[mpc]\n[mpc.cost]\noutputs = [{ signal = \"y\" }]\n");
    assert!(message.contains("missing field `weight`"), "{message}");
    assert_eq!(line, Some(3));
    let (message, line) = parse_error("[mpc]\ncost = \"l2\"\n");
    assert!(message.contains("unknown variant `l2`"), "{message}");
    assert_eq!(line, Some(2));
    let (message, _) = parse_error("[mpc.solver]\nmip_gap = 0.1\n");
    assert!(message.contains("`[solver]` table"), "{message}");
}
