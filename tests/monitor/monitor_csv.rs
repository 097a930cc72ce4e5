//! `monitor::read_csv`: CSV text → trace, and every way a CSV file can be wrong.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use crate::monitor_common::Builder;
use stlc::hir::SignalId;
use stlc::monitor::{self, MonitorError};

fn spec(period: f64) -> stlc::hir::Spec {
    Builder::new(period, &["x", "y"]).spec
}

fn read(text: &str, signals: &[u32]) -> Result<monitor::CsvTrace, MonitorError> {
    let ids: Vec<SignalId> = signals.iter().map(|&s| SignalId(s)).collect();
    monitor::read_csv(text.as_bytes(), "t.csv", &spec(60.0), &ids)
}

#[test]
fn reads_named_columns_in_any_order_and_ignores_others() {
    let t = read("time,junk,y,x\n0,a,1,2\n60,b,3,4\n", &[0, 1]).unwrap();
    assert_eq!(t.times, [0.0, 60.0]);
    assert_eq!(t.trace.len(), 2);
    assert_eq!(t.trace.signal(SignalId(0)).unwrap(), [2.0, 4.0]);
    assert_eq!(t.trace.signal(SignalId(1)).unwrap(), [1.0, 3.0]);
}

#[test]
fn only_the_signals_asked_for_are_required() {
    let t = read("t,x\n0,1\n", &[0]).unwrap();
    assert_eq!(t.trace.signal(SignalId(1)), None);
}

#[test]
fn one_row_is_a_trace_and_time_may_start_anywhere() {
    let t = read("t,x\n3600,1\n", &[0]).unwrap();
    assert_eq!(t.trace.len(), 1);
    let t = read("t,x\n3600,1\n3660.03,2\n3720,3\n", &[0]).unwrap();
    assert_eq!(t.trace.len(), 3);
}

#[test]
fn whitespace_around_cells_is_accepted() {
    let t = read("time, x\n 0 , 1.5\n60,  -2e-3 \n", &[0]).unwrap();
    assert_eq!(t.trace.signal(SignalId(0)).unwrap(), [1.5, -2e-3]);
}

#[test]
fn errors_name_line_and_column() {
    let err = |text: &str| read(text, &[0, 1]).unwrap_err();
    let e = err("time,x\n0,1\n");
    assert!(
        matches!(&e, MonitorError::MissingColumn(m) if m.name == "y"),
        "{e}"
    );
    let e = err("time,x,yy\n0,1,2\n");
    let MonitorError::MissingColumn(m) = &e else {
        panic!("{e}")
    };
    assert_eq!(
        m.help,
        "did you mean `yy`? the signal columns are `x`, `yy`"
    );
    let e = err("time,x,y\n0,1,2\n60,1,NaN\n");
    assert_eq!(
        e.to_string(),
        "`NaN` in column `y` at line 3 of `t.csv` is not a finite number"
    );
    let e = err("time,x,y\n0,1,2\nx,1,2\n");
    assert_eq!(
        e.to_string(),
        "`x` in column `time` at line 3 of `t.csv` is not a finite number"
    );
    let e = err("time,x,y\n0,1e999,2\n");
    assert!(
        matches!(&e, MonitorError::BadValue(b) if b.text == "1e999"),
        "{e}"
    );
    let e = err("time,x,y\n0,1,2\n60,1,2\n60,1,2\n");
    assert_eq!(
        e.to_string(),
        "time `60` at line 4 of `t.csv` does not come after `60`"
    );
    let e = err("time,x,y\n0,1,2\n60,1,2\n180,1,2\n");
    assert_eq!(
        e.to_string(),
        "time `180` at line 4 of `t.csv` is off the sampling grid: expected 120 s (period 60 s)"
    );
    // A wrong period shows up as drift: 59 s steps leave the 60 s grid at once.
    let e = err("time,x,y\n0,1,2\n59,1,2\n");
    assert!(matches!(e, MonitorError::NonUniformTime(_)));
    assert!(matches!(err("time,x,y\n"), MonitorError::EmptyTrace(_)));
    assert!(matches!(err(""), MonitorError::CsvRead(_)));
    assert!(matches!(err("time,x,y\n0,1\n"), MonitorError::CsvRead(_)));
}

#[test]
fn codes_are_stable() {
    use miette::Diagnostic;
    let code = |text: &str| {
        read(text, &[0])
            .unwrap_err()
            .code()
            .map(|c| c.to_string())
            .unwrap()
    };
    assert_eq!(code("time,y\n0,1\n"), "stlc::monitor::missing_column");
    assert_eq!(code("time,x\n0,inf\n"), "stlc::monitor::bad_value");
    assert_eq!(code("time,x\n60,1\n0,1\n"), "stlc::monitor::unsorted_time");
    assert_eq!(
        code("time,x\n0,1\n61,1\n"),
        "stlc::monitor::non_uniform_time"
    );
    assert_eq!(code("time,x\n"), "stlc::monitor::empty_trace");
}

proptest::proptest! {
    /// Arbitrary bytes (and near-CSV text) never panic the reader: a trace or a typed error.
    #[test]
    fn any_input_gives_a_trace_or_an_error(
        bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..200),
        text in "(time,x,y\n)?([0-9.eE+-]{0,4}(,[0-9a-z.-]{0,4}){0,3}\n){0,6}",
    ) {
        let ids = [SignalId(0), SignalId(1)];
        let _ = monitor::read_csv(bytes.as_slice(), "t.csv", &spec(1.0), &ids);
        let _ = monitor::read_csv(text.as_bytes(), "t.csv", &spec(1.0), &ids);
    }
}

/// A reader that hands out at most `chunk` bytes per call, as a pipe or a slow disk may: rows
/// then straddle the reader's buffer at every possible byte.
struct Trickle<'a> {
    bytes: &'a [u8],
    chunk: usize,
}

impl std::io::Read for Trickle<'_> {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        let n = self.chunk.min(out.len()).min(self.bytes.len());
        let (head, tail) = self.bytes.split_at(n);
        out[..n].copy_from_slice(head);
        self.bytes = tail;
        Ok(n)
    }
}

/// One row of `rows_in_every_layout`'s traces, written in one of the layouts a CSV file may
/// use: plain, with spaces, quoted, with a CRLF break, or followed by a blank line.
fn row_text(time: f64, x: f64, y: f64, layout: u8) -> String {
    match layout % 5 {
        0 => format!("{time},{x},junk,{y}\n"),
        1 => format!(" {time} , {x} ,junk, {y}\n"),
        2 => format!("\"{time}\",\"{x}\",\"a,b\",{y}\n"),
        3 => format!("{time},{x},junk,{y}\r\n"),
        _ => format!("{time},{x},junk,{y}\n\n"),
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
    /// Whatever the layout of each row and however the input arrives, the reader returns the
    /// values written, and an error names the line it is on.
    #[test]
    fn rows_in_every_layout_read_the_same_in_any_chunking(
        values in proptest::collection::vec((-1e6f64..1e6, -1e6f64..1e6, 0u8..5), 1..40),
        chunk in 1usize..24,
        last_newline in proptest::prelude::any::<bool>(),
        bad_row in proptest::option::of(0usize..40),
    ) {
        let mut text = String::from("time,x,junk,y\n");
        for (k, &(x, y, layout)) in values.iter().enumerate() {
            text.push_str(&row_text(k as f64, x, y, layout));
        }
        if !last_newline {
            text.truncate(text.trim_end().len());
        }
        let ids = [SignalId(0), SignalId(1)];
        let trickle = Trickle { bytes: text.as_bytes(), chunk };
        let t = monitor::read_csv(trickle, "t.csv", &spec(1.0), &ids).unwrap();
        let xs: Vec<f64> = values.iter().map(|v| v.0).collect();
        let ys: Vec<f64> = values.iter().map(|v| v.1).collect();
        proptest::prop_assert_eq!(t.trace.signal(SignalId(0)).unwrap(), xs.as_slice());
        proptest::prop_assert_eq!(t.trace.signal(SignalId(1)).unwrap(), ys.as_slice());

        // The same trace with one cell spoilt: the error names its line (the header is
        // line 1, blank lines count).
        if let Some(bad) = bad_row.filter(|&b| b < values.len()) {
            let mut spoilt = String::from("time,x,junk,y\n");
            let mut line = 1;
            let mut bad_line = 0;
            for (k, &(x, y, layout)) in values.iter().enumerate() {
                let row = row_text(k as f64, x, y, layout);
                line += 1;
                if k == bad {
                    bad_line = line;
                    spoilt.push_str(&row.replacen(&format!("{x}"), "oops", 1));
                } else {
                    spoilt.push_str(&row);
                }
                line += row.matches('\n').count() - 1;
            }
            let trickle = Trickle { bytes: spoilt.as_bytes(), chunk };
            let e = monitor::read_csv(trickle, "t.csv", &spec(1.0), &ids).unwrap_err();
            let MonitorError::BadValue(b) = &e else {
                panic!("{e}")
            };
            proptest::prop_assert_eq!(b.line, bad_line as u64);
            proptest::prop_assert_eq!(b.column.as_str(), "x");
        }
    }
}

/// A trace of `rows` rows over `time,x,y`, with a blank line and a CRLF row now and then.
fn long_trace(rows: usize) -> String {
    let mut text = String::from("time,x,y\n");
    for k in 0..rows {
        let x = (k as f64 * 0.37).sin();
        match k % 4999 {
            0 => text.push_str(&format!("{k},{x},{k}\r\n\n")),
            _ => text.push_str(&format!("{k},{x},{}\n", -x)),
        }
    }
    text
}

#[test]
fn a_mapped_file_reads_as_the_same_text_from_a_reader() {
    let dir = std::env::temp_dir().join(format!("stlc-mapped-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ids = [SignalId(0), SignalId(1)];
    // Large enough to be cut into several pieces on any number of cores.
    let good = long_trace(200_000);
    let spoilt = format!("{good}200000,1,oops\n");
    for (name, text) in [("good.csv", good), ("spoilt.csv", spoilt)] {
        let path = dir.join(name);
        std::fs::write(&path, &text).unwrap();
        let file = std::fs::File::open(&path).unwrap();
        let mapped = monitor::read_csv_file(&file, "t.csv", &spec(1.0), &ids);
        let trickle = Trickle {
            bytes: text.as_bytes(),
            chunk: 4093,
        };
        let streamed = monitor::read_csv(trickle, "t.csv", &spec(1.0), &ids);
        match (mapped, streamed) {
            (Ok(a), Ok(b)) => {
                assert_eq!(a.trace.len(), 200_000);
                assert_eq!(a, b);
            }
            (Err(a), Err(b)) => {
                assert_eq!(a.to_string(), b.to_string());
                // The header, 200 000 rows and a blank line after 41 of them.
                assert!(a.to_string().contains("line 200043"), "{a}");
            }
            (a, b) => panic!("{name}: {a:?} against {b:?}"),
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_endless_line_stops_the_reader_at_the_line_limit() {
    let e = monitor::read_csv(
        // `std::io::repeat(0)`: an endless input without a line break, as `/dev/zero` is.
        std::io::Read::chain(&b"time,x\n0,1\n"[..], std::io::repeat(0)),
        "t.csv",
        &spec(1.0),
        &[SignalId(0)],
    )
    .unwrap_err();
    let MonitorError::LineTooLong(long) = &e else {
        panic!("{e}")
    };
    assert_eq!(long.line, 3);
}
