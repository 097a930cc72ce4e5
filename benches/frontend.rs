//! Front-end throughput: parse + check of a generated 10 MB spec file, and its peak heap.
//!
//! `cargo bench --bench frontend`. The machine is shared, so absolute figures vary; the
//! `baseline/utf8_validate` group (UTF-8 validation of the same bytes, a memory-bound pass)
//! is measured in the same run and the report gives ratios against it. Peak heap is
//! measured with a counting global allocator around one `check_source` call and printed
//! once at start-up.

use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::sync::atomic::{AtomicUsize, Ordering};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use stlc::check::{CheckOptions, check_source};
use stlc::span::Source;

/// The system allocator, counting live and peak bytes.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: delegates to `System`; the counters do not affect allocation.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                let now = LIVE.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size
                    - layout.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Target size of the generated spec.
const SIZE: usize = 10 * 1024 * 1024;

/// A deterministic spec of about `SIZE` bytes: signals, params, lets and specs using every
/// operator, with comments, in the shape of hand-written files.
fn generate() -> String {
    let mut s = String::with_capacity(SIZE + 4096);
    s.push_str("// generated benchmark spec\nperiod 60 s;\n");
    for i in 0..50 {
        s.push_str(&format!(
            "input u{i} : kW in [0, 26.5];\noutput y{i} : degC in [0, 100];\n"
        ));
    }
    s.push_str("disturbance w : degC;\nparam t_start = 420 s;\nconst hi = 26.5 kW;\n\n");
    let mut i = 0usize;
    while s.len() < SIZE {
        let (a, b) = (i % 50, (i * 7 + 3) % 50);
        s.push_str(&format!(
            "// requirement group {i}\n\
             let on{i} = u{a} >= 21.2 kW && u{a} <= hi;\n\
             let warm{i} = y{b} - 0.5 * w >= 40 degC || y{a} + 2 * (y{b} - 45 degC) > 30;\n\
             spec phi{i} = always[t_start, end] (warm{i} -> eventually[0 s, 10 min] on{i}) && \
             (y{a} <= 90 degC until[0 s, 1 h] historically[0 s, 5 min] !on{i});\n"
        ));
        i += 1;
    }
    s
}

fn bench(c: &mut Criterion) {
    let text = generate();
    let src = Source::new("bench.stl", text.as_str());
    let opts = CheckOptions::default();

    // Peak heap of one check, beyond the source text itself.
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let checked = check_source(&src, &opts);
    let peak = PEAK.load(Ordering::Relaxed) - before;
    assert!(
        checked.spec.is_some(),
        "{}",
        checked.diagnostics.render_plain(&src)
    );
    drop(checked);
    eprintln!(
        "frontend: {:.1} MB spec, peak heap during check {:.1} MB = {:.1}x the file size",
        text.len() as f64 / 1e6,
        peak as f64 / 1e6,
        peak as f64 / text.len() as f64
    );

    let mut g = c.benchmark_group("frontend");
    g.throughput(Throughput::Bytes(text.len() as u64));
    g.sample_size(10);
    g.bench_function("baseline/utf8_validate", |b| {
        b.iter(|| black_box(std::str::from_utf8(black_box(text.as_bytes())).is_ok()))
    });
    g.bench_function("parse", |b| {
        b.iter(|| black_box(stlc::syntax::parse(black_box(&src)).errors.len()))
    });
    g.bench_function("parse+check", |b| {
        b.iter(|| black_box(check_source(black_box(&src), &opts).spec.is_some()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
