//! HiGHS reads back the LP and MPS files we write and finds the same optimum as a direct
//! solve of the model, for every example spec and compile fixture, in both encodings (the
//! boolean ones get an objective over the signal columns, so that the optimum is not trivial).
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use std::path::{Path, PathBuf};

use stlc::check::{CheckOptions, check_source};
use stlc::milp::highs::solve_file;
use stlc::milp::print::{lp, mps};
use stlc::milp::{
    CompileOptions, EncodeOptions, Encoding, RobustGoal, SolveOptions, SolveStatus, VarKind,
    compile, solve,
};
use stlc::span::Source;

fn files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = ["specs", "tests/fixtures/compile"]
        .iter()
        .flat_map(|dir| std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(dir)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "stl"))
        .collect();
    files.sort();
    files
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("stlc-readback-{}-{name}", std::process::id()))
}

#[test]
fn highs_reads_back_lp_and_mps() {
    let mut checked_models = 0;
    for path in files() {
        let text = std::fs::read_to_string(&path).unwrap();
        let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
        let spec = check_source(&Source::new(stem.clone(), text), &CheckOptions::default())
            .spec
            .unwrap();
        for (label, encoding) in [
            ("boolean", Encoding::Boolean),
            ("robust", Encoding::Robust(RobustGoal::Maximize)),
        ] {
            let mut compiled = compile(
                &spec,
                &CompileOptions {
                    horizon: 6,
                    end: None,
                    encode: EncodeOptions {
                        encoding,
                        ..EncodeOptions::default()
                    },
                },
            )
            .unwrap();
            if encoding == Encoding::Boolean {
                // Alternate signs so that some columns are pushed up, some down; plus an offset.
                let signal_columns: Vec<_> = (0..compiled.model.num_vars())
                    .map(|i| stlc::milp::VarId(i as u32))
                    .filter(|&v| {
                        let var = compiled.model.var(v).unwrap();
                        var.kind == VarKind::Continuous && var.signal.is_some()
                    })
                    .collect();
                for (i, v) in signal_columns.into_iter().enumerate() {
                    compiled
                        .model
                        .add_objective_term(v, if i % 2 == 0 { 1.0 } else { -0.5 });
                }
                compiled
                    .model
                    .add_objective(&stlc::milp::LinExpr::constant(3.25), 1.0);
            }
            let direct = solve(&compiled.model, &SolveOptions::default()).unwrap();
            for (ext, text) in [
                ("lp", lp(&compiled.model, &stem)),
                ("mps", mps(&compiled.model, &stem)),
            ] {
                let file = tmp(&format!("{stem}-{label}.{ext}"));
                std::fs::write(&file, text).unwrap();
                let read = solve_file(&file).unwrap();
                std::fs::remove_file(&file).unwrap();
                let what = format!("{stem} {label} {ext}");
                assert_eq!(read.num_cols, compiled.model.num_vars(), "{what}");
                assert_eq!(read.status, direct.status, "{what}");
                if direct.status == SolveStatus::Optimal {
                    let (a, b) = (read.objective.unwrap(), direct.objective.unwrap());
                    assert!(
                        (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
                        "{what}: {a} vs {b}"
                    );
                }
                checked_models += 1;
            }
        }
    }
    assert!(checked_models >= 4 * 7, "{checked_models}");
}
