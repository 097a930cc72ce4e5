//! The language server's heap over 10 000 edits (issue 27): a keystroke and its undo, with
//! the diagnostics the server publishes after each, leave the live heap where it was.
//!
//! The global allocator is a counting one, so this test has a binary of its own, without the
//! test harness (`harness = false`): no other thread allocates while it counts.

use std::alloc::System;
use std::str::FromStr;

use lsp_types::{Position, Range, TextDocumentContentChangeEvent, Uri};
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};
use stlc::CheckOptions;
use stlc::lsp::Engine;

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// Edits measured, each a keystroke and its undo.
const EDITS: usize = 10_000;
/// Edits before the measurement, so that buffers reach the sizes they keep.
const WARM_UP: usize = 100;

fn change(start: Position, end: Position, text: &str) -> TextDocumentContentChangeEvent {
    TextDocumentContentChangeEvent {
        range: Some(Range { start, end }),
        range_length: None,
        text: text.to_owned(),
    }
}

/// Types `y` after the first `y` of `phi1` (an error: `yy` is unknown), publishes the
/// diagnostics, deletes it, publishes again.
fn keystroke(engine: &mut Engine, uri: &Uri, version: &mut i32) {
    let at = Position {
        line: 14,
        character: 34,
    };
    let after = Position {
        line: 14,
        character: 35,
    };
    *version += 2;
    engine
        .change(uri, *version, &[change(at, at, "y")])
        .expect("open");
    let broken = engine.diagnostics(uri).expect("open");
    assert_eq!(broken.len(), 1);
    engine
        .change(uri, *version + 1, &[change(at, after, "")])
        .expect("open");
    assert!(engine.diagnostics(uri).expect("open").is_empty());
}

fn main() {
    let uri = Uri::from_str("file:///work/spec.stl").expect("a valid URI");
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl"))
            .expect("specs/warm_water.stl is readable");
    let mut engine = Engine::new(CheckOptions::default());
    engine.open(&uri, text, 0);
    let mut version = 0;
    for _ in 0..WARM_UP {
        keystroke(&mut engine, &uri, &mut version);
    }
    let region = Region::new(GLOBAL);
    for _ in 0..EDITS {
        keystroke(&mut engine, &uri, &mut version);
    }
    let stats = region.change();
    // Every edit allocated (a new parse, the diagnostics) and gave it all back: the bytes and
    // the blocks (reallocations count on both sides, in bytes).
    assert!(stats.allocations > EDITS, "{stats:?}");
    assert_eq!(stats.bytes_allocated, stats.bytes_deallocated, "{stats:?}");
    assert_eq!(stats.allocations, stats.deallocations, "{stats:?}");
    println!(
        "{EDITS} edits: {} allocations, {} bytes allocated and freed, no growth",
        stats.allocations, stats.bytes_allocated
    );
}
