//! Language-server latency: diagnostics after a one-character edit, for the shipped
//! warm-water spec and for a generated 10 000-line spec (issue 27 asks for 5 ms and 50 ms).
//!
//! `cargo bench --bench lsp`. One iteration inserts a space at the start of the file,
//! computes the diagnostics the server would publish, and deletes the space again.

use std::hint::black_box;
use std::str::FromStr;

use criterion::{Criterion, criterion_group, criterion_main};
use lsp_types::{Position, Range, TextDocumentContentChangeEvent, Uri};
use stlc::CheckOptions;
use stlc::lsp::Engine;

/// Lines of the large generated spec.
const LARGE_LINES: usize = 10_000;

/// A spec of `LARGE_LINES` lines: a header, then one requirement per line.
fn large_spec() -> String {
    let mut s = String::from("period 60 s;\noutput y : degC in [0, 100];\n");
    for i in 2..LARGE_LINES {
        s.push_str(&format!(
            "spec s{i} = always[0 s, 10 min] (y >= {} degC);\n",
            i % 100
        ));
    }
    s
}

fn change(at: Position, end: Position, text: &str) -> TextDocumentContentChangeEvent {
    TextDocumentContentChangeEvent {
        range: Some(Range { start: at, end }),
        range_length: None,
        text: text.to_owned(),
    }
}

fn bench(c: &mut Criterion) {
    let Ok(uri) = Uri::from_str("file:///bench.stl") else {
        return;
    };
    let warm_water = include_str!("../specs/warm_water.stl").to_owned();
    let mut group = c.benchmark_group("lsp/diagnostics_after_keystroke");
    for (name, text) in [("warm_water", warm_water), ("10k_lines", large_spec())] {
        let mut engine = Engine::new(CheckOptions::default());
        engine.open(&uri, text, 0);
        let start = Position::default();
        let after = Position {
            line: 0,
            character: 1,
        };
        let mut version = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                version += 2;
                let typed = engine.change(&uri, version, &[change(start, start, " ")]);
                let diags = engine.diagnostics(&uri);
                let undone = engine.change(&uri, version + 1, &[change(start, after, "")]);
                black_box((typed, diags, undone))
            });
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
