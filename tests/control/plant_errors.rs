//! Rendered diagnostics of bad plant files, bad data and singular data (snapshots of the
//! plain, colourless miette rendering a user sees).
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use crate::common::render;
use stlc::koopman::{self, Dictionary};
use stlc::plant::Plant;

const HEADER: &str = "x1_0,x2_0,x3_0,x4_0,x5_0,x6_0,u,x1_1,x2_1,x3_1,x4_1,x5_1,x6_1";
const ROW: &str = "15,15,15,15,15,15,26.5,22,21,20,19,18,17";

#[test]
fn rendered_errors() {
    let plant = Plant::preset("reconstructed").unwrap();
    let csv = |text: String| koopman::read_csv_from(text.as_bytes(), "data.csv", &plant, 10.0);
    let bad_toml = "name = \"x\"\nschema = \"stlc.plant\"\nversion = 1\n[time]\nunit = \"s\"\n[[state]]\nname = \"T\"\nunit = \"degC\"\nbogus = 3\n";
    let singular = csv(format!("{HEADER}\n{}", format!("{ROW}\n").repeat(40))).unwrap();
    // Forty transitions whose states vary but whose input `u` (or whose scale) is wrong.
    let varied = |u: f64, scale: f64| {
        let rows: String = (0..40)
            .map(|k| {
                let x: Vec<String> = (0..13)
                    .map(|j| match j {
                        6 => u.to_string(),
                        _ => (scale * (15.0 + ((k * 7 + j * 3) % 11) as f64)).to_string(),
                    })
                    .collect();
                x.join(",") + "\n"
            })
            .collect();
        csv(format!("{HEADER}\n{rows}")).unwrap()
    };
    let cases: Vec<(&str, String)> = vec![
        ("unknown preset", render(&Plant::load("warm").unwrap_err())),
        (
            "plant file syntax",
            render(&Plant::from_toml_str(bad_toml, "bad.toml").unwrap_err()),
        ),
        (
            "wrong column count",
            render(&csv(format!("{HEADER}\n{ROW}\n1,2\n")).unwrap_err()),
        ),
        (
            "bad header",
            render(&csv(format!("x1,x2\n{ROW}\n")).unwrap_err()),
        ),
        (
            "nan",
            render(&csv(format!("{HEADER}\n{}\n", ROW.replace("26.5", "nan"))).unwrap_err()),
        ),
        (
            "singular data",
            render(&koopman::fit_edmd(&plant, &Dictionary::paper(), &singular, 60.0).unwrap_err()),
        ),
        (
            "input never moved",
            render(
                &koopman::fit_edmd(&plant, &Dictionary::paper(), &varied(0.0, 1.0), 60.0)
                    .unwrap_err(),
            ),
        ),
        (
            "overflowing observable",
            render(
                &koopman::fit_edmd(&plant, &Dictionary::paper(), &varied(26.5, 1e120), 60.0)
                    .unwrap_err(),
            ),
        ),
        (
            "bad dictionary line",
            render(
                &Dictionary::parse("x1\nx3^^2\n", "dict.txt", &["x1".into(), "x3".into()])
                    .unwrap_err(),
            ),
        ),
        (
            "non-finite state",
            render(
                &plant
                    .step_signals(
                        &[15.0, f64::NAN, 15.0, 15.0, 15.0, 15.0],
                        &[26.5],
                        &[10.0],
                        60.0,
                    )
                    .unwrap_err(),
            ),
        ),
    ];
    let text: String = cases
        .iter()
        .map(|(name, r)| format!("----- {name}\n{r}\n"))
        .collect();
    insta::assert_snapshot!(text);
}
