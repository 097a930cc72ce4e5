//! `Trace`: validated in-memory signals (one finite `Vec<f64>` per [`SignalId`], all of one
//! length `>= 1`), the input of every monitor entry point.

use crate::hir::SignalId;

use super::error::{DuplicateSignal, EmptyTrace, LengthMismatch, MonitorError, NonFiniteSample};

/// Sampled signals of one run: sample `k` of every signal is the value at time `k * h`.
///
/// INVARIANT: `len >= 1`, every present signal has exactly `len` finite values.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    len: usize,
    /// Indexed by [`SignalId::index`]; `None` for signals the trace does not carry.
    signals: Vec<Option<Vec<f64>>>,
}

impl Trace {
    /// A trace from its signals; the length is that of the signals.
    ///
    /// Errors: no signal or no sample ([`EmptyTrace`]), signals of different lengths, a
    /// non-finite value, a signal given twice.
    pub fn new(
        signals: impl IntoIterator<Item = (SignalId, Vec<f64>)>,
    ) -> Result<Trace, MonitorError> {
        let signals: Vec<_> = signals.into_iter().collect();
        let len = signals.first().map_or(0, |(_, v)| v.len());
        Trace::with_len(len, signals)
    }

    /// A trace of `len` samples; useful when a spec reads no signal (`always true`) and the
    /// run length is known from elsewhere. Same checks as [`Trace::new`].
    pub fn with_len(
        len: usize,
        signals: impl IntoIterator<Item = (SignalId, Vec<f64>)>,
    ) -> Result<Trace, MonitorError> {
        if len == 0 {
            return Err(EmptyTrace.into());
        }
        let mut slots: Vec<Option<Vec<f64>>> = Vec::new();
        for (id, values) in signals {
            if values.len() != len {
                return Err(LengthMismatch {
                    signal: id,
                    expected: len,
                    found: values.len(),
                }
                .into());
            }
            if let Some((sample, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite())
            {
                return Err(NonFiniteSample {
                    signal: id,
                    sample,
                    value,
                }
                .into());
            }
            if slots.len() <= id.index() {
                slots.resize(id.index() + 1, None);
            }
            match slots.get_mut(id.index()) {
                Some(slot @ None) => *slot = Some(values),
                _ => return Err(DuplicateSignal { signal: id }.into()),
            }
        }
        Ok(Trace {
            len,
            signals: slots,
        })
    }

    /// Number of samples (at least 1).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always `false`: a trace has at least one sample. Present for the `len` convention.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The values of a signal, if the trace carries it.
    pub fn signal(&self, id: SignalId) -> Option<&[f64]> {
        self.signals.get(id.index()).and_then(|s| s.as_deref())
    }

    /// The first `len` samples (the trace itself when `len` is not shorter).
    ///
    /// Errors: `len == 0`.
    pub fn truncated(&self, len: usize) -> Result<Trace, MonitorError> {
        if len == 0 {
            return Err(EmptyTrace.into());
        }
        let len = len.min(self.len);
        Ok(Trace {
            len,
            signals: self
                .signals
                .iter()
                .map(|s| s.as_ref().map(|v| v.iter().take(len).copied().collect()))
                .collect(),
        })
    }
}
