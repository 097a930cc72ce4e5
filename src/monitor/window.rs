//! Windowed operators over whole signals: `always`/`eventually` (sliding-window min/max) and
//! bounded `until`, each in O(n) time for a signal of n samples whatever the window.
//!
//! Both use the van Herk / Gil-Werman block decomposition: cut the signal into blocks of the
//! window length `w`; a window starting at `j` then covers the tail of `j`'s block and a head
//! of the next one. A backward scan of each block gives the tails, a forward scan of the next
//! block gives the heads, and one combination per sample gives the answer: about three
//! lattice operations per sample, no data-dependent branches, and a working set of two
//! blocks (the scans stay in cache even for large windows). Lemire's deque would also be
//! O(n) but branches on the data for every sample.

use super::domain::Domain;

/// Which lattice operation a window folds with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Fold {
    /// `min` / `&&` (`always`, `historically`); empty window = top.
    Meet,
    /// `max` / `||` (`eventually`, `once`); empty window = bottom.
    Join,
}

/// `out[i] = fold(x[i + lo ..= min(i + hi, n - 1)])`, the identity where the window is empty
/// (`i + lo > n - 1`); `hi = None` is `end` (up to the last sample). Works in place.
pub(crate) fn future_window<D: Domain>(
    x: Vec<D>,
    lo: usize,
    hi: Option<usize>,
    fold: Fold,
) -> Vec<D> {
    match fold {
        Fold::Meet => future_window_with(x, lo, hi, D::TOP, D::meet),
        Fold::Join => future_window_with(x, lo, hi, D::BOTTOM, D::join),
    }
}

fn future_window_with<D: Domain>(
    mut x: Vec<D>,
    lo: usize,
    hi: Option<usize>,
    identity: D,
    op: impl Fn(D, D) -> D + Copy,
) -> Vec<D> {
    let n = x.len();
    // Shift left by `lo`: sample i then reads x[i ..] instead of x[i + lo ..].
    x.drain(..lo.min(n));
    match hi {
        None => suffix_in_place(&mut x, &op),
        Some(hi) => sliding_in_place(&mut x, hi.saturating_sub(lo).saturating_add(1), op),
    }
    x.resize(n, identity);
    x
}

fn suffix_in_place<D: Copy>(block: &mut [D], op: &impl Fn(D, D) -> D) {
    if let Some((last, rest)) = block.split_last_mut() {
        let mut acc = *last;
        for v in rest.iter_mut().rev() {
            acc = op(*v, acc);
            *v = acc;
        }
    }
}

/// `y[k] := op(y[k ..= min(k + w - 1, m - 1)])` for `w >= 1` (van Herk / Gil-Werman), in
/// place: block `k` is overwritten only after the head of block `k + 1`, still intact, has
/// been read.
pub(crate) fn sliding_in_place<D: Copy>(y: &mut [D], w: usize, op: impl Fn(D, D) -> D + Copy) {
    let w = w.clamp(1, y.len().max(1));
    let Some(&seed) = y.first() else { return };
    if w == 1 {
        return;
    }
    // Head scans of the next block, padded with its last value: a window cut by the end of
    // the signal reads the scan of the whole (short) last block. Pre-sized and written in
    // place: `push` in the hot loop made it several times slower.
    let mut head: Vec<D> = vec![seed; w];
    let mut rest = y;
    while let Some((block, tail)) = rest.split_at_mut_checked(w.min(rest.len())) {
        let next = tail.get(..w.min(tail.len())).unwrap_or(&[]);
        let (Some((last, body)), Some((&first, next_rest)), Some((h0, h_rest))) = (
            block.split_last_mut(),
            next.split_first(),
            head.split_first_mut(),
        ) else {
            // The last block: its windows end inside it.
            suffix_in_place(block, &op);
            break;
        };
        // The tail scan of this block and the head scan of the next are independent chains;
        // running them in one loop lets the CPU overlap their latencies.
        let mut tail_acc = *last;
        let mut head_acc = first;
        *h0 = head_acc;
        let mut body_rev = body.iter_mut().rev();
        let mut head_slots = h_rest.iter_mut();
        // `next_rest` first: `zip` stops on it without taking an element of `body_rev`.
        for ((&x, v), h) in next_rest.iter().zip(&mut body_rev).zip(&mut head_slots) {
            tail_acc = op(*v, tail_acc);
            *v = tail_acc;
            head_acc = op(head_acc, x);
            *h = head_acc;
        }
        for v in body_rev {
            tail_acc = op(*v, tail_acc);
            *v = tail_acc;
        }
        for h in head_slots {
            *h = head_acc;
        }
        // The window at `block[k]`, k >= 1, is block[k..] plus the first k values of the
        // next block.
        for (o, &h) in block.iter_mut().skip(1).zip(head.iter()) {
            *o = op(*o, h);
        }
        rest = tail;
    }
}

/// [`sliding_in_place`] on a copy.
pub(crate) fn sliding<D: Copy>(y: &[D], w: usize, op: impl Fn(D, D) -> D + Copy) -> Vec<D> {
    let mut out = y.to_vec();
    sliding_in_place(&mut out, w, op);
    out
}

/// `p until[lo, hi] q` at every sample (`hi = None` for `end`):
/// `out[i] = max over t in [i+lo, min(i+hi, n-1)] of min(q[t], min(p[i ..= t-1]))`, an empty
/// inner range being top and an empty window bottom.
///
/// Algorithm, O(n) time and O(n + w) memory:
/// 1. For `t >= i + lo` the inner range splits into `p[i .. i+lo)` and `p[i+lo .. t)`, and a
///    `min` with a constant distributes over `max`, so
///    `out[i] = min(A[i], V[i + lo])` with `A[i] = min(p[i .. i+lo))` (a sliding window) and
///    `V[j] = max over t in [j, j+w-1] of min(q[t], min(p[j .. t)))`, `w = hi - lo + 1`.
/// 2. For `end`, `V` is the untimed until: `V[j] = max(q[j], min(p[j], V[j+1]))`, one
///    backward scan.
/// 3. For a finite `w`, cut into blocks of `w` as for [`sliding`]. For `j` in a block ending
///    before `e`, `V[j] = max(R[j], min(S[j], G[j + w - 1]))`, where `R` is the untimed until
///    restarted at each block end, `S[j] = min(p[j .. e))` (both one backward scan of the
///    block) and `G[t] = max over s in [e, t] of min(q[s], min(p[e .. s)))` (one forward scan
///    of the next block, `G[t] = max(G[t-1], min(q[t], min(p[e .. t))))`).
pub(crate) fn until<D: Domain>(p: &[D], mut q: Vec<D>, lo: usize, hi: Option<usize>) -> Vec<D> {
    let n = p.len().min(q.len());
    q.truncate(n);
    let p_tail = p.get(lo..n).unwrap_or(&[]);
    // Shift left by `lo` (as for the windows) and compute V in q's buffer: every large
    // buffer allocated per operator costs page faults on a 10^6-sample trace.
    q.drain(..lo.min(n));
    let mut out = match hi {
        None => untimed_until(p_tail, q),
        Some(hi) => bounded_until(p_tail, q, hi.saturating_sub(lo).saturating_add(1)),
    };
    if lo > 0 {
        // `A[i]` for i < n - lo: the window p[i .. i+lo) lies inside the trace.
        let before = sliding(p, lo, D::meet);
        for (o, &a) in out.iter_mut().zip(before.iter()) {
            *o = a.meet(*o);
        }
    }
    out.resize(n, D::BOTTOM);
    out
}

fn untimed_until<D: Domain>(p: &[D], mut q: Vec<D>) -> Vec<D> {
    let mut acc = D::BOTTOM;
    for (o, &pj) in q.iter_mut().zip(p.iter()).rev() {
        acc = o.join(pj.meet(acc));
        *o = acc;
    }
    q
}

/// V over `[0, w-1]` (step 3 of [`until`]), computed in `q`'s buffer: block `k` of `q` is
/// overwritten only after its own values were read by the backward scan, and the forward
/// scan reads block `k + 1`, still intact.
fn bounded_until<D: Domain>(p: &[D], mut q: Vec<D>, w: usize) -> Vec<D> {
    let m = p.len().min(q.len());
    q.truncate(m);
    let w = w.clamp(1, m.max(1));
    let mut suffix_p: Vec<D> = Vec::with_capacity(w);
    // Pre-sized and written in place (see `sliding_in_place`).
    let mut head: Vec<D> = vec![D::BOTTOM; w];
    let mut rest: &mut [D] = q.as_mut_slice();
    let mut p_rest = p;
    while let Some((block, tail)) = rest.split_at_mut_checked(w.min(rest.len())) {
        if block.is_empty() {
            break;
        }
        let (pb, p_tail) = p_rest
            .split_at_checked(block.len())
            .unwrap_or((p_rest, &[]));
        let qn = tail.get(..w.min(tail.len())).unwrap_or(&[]);
        let pn = p_tail.get(..w.min(p_tail.len())).unwrap_or(&[]);
        suffix_p.clear();
        suffix_p.resize(block.len(), D::TOP);
        // Backward over this block: R (until restarted at the block end, written over q)
        // and S (suffix min of p); forward over the next block: G. The chains are
        // independent, so the first loop runs them side by side for the CPU to overlap.
        let mut r = D::BOTTOM;
        let mut s = D::TOP;
        let mut back = block
            .iter_mut()
            .zip(suffix_p.iter_mut())
            .zip(pb.iter())
            .rev();
        let mut g = D::BOTTOM;
        let mut inner = D::TOP;
        let mut head_slots = head.iter_mut();
        // The next block first: `zip` stops on it without taking an element of `back`.
        for (((&pt, &qt), h), ((o, sp), &pj)) in
            pn.iter().zip(qn.iter()).zip(&mut head_slots).zip(&mut back)
        {
            r = o.join(pj.meet(r));
            s = pj.meet(s);
            *o = r;
            *sp = s;
            g = g.join(qt.meet(inner));
            inner = inner.meet(pt);
            *h = g;
        }
        for h in head_slots {
            *h = g;
        }
        for ((o, sp), &pj) in back {
            r = o.join(pj.meet(r));
            s = pj.meet(s);
            *o = r;
            *sp = s;
        }
        if qn.is_empty() {
            break;
        }
        for ((o, &sp), &h) in block
            .iter_mut()
            .zip(suffix_p.iter())
            .skip(1)
            .zip(head.iter())
        {
            *o = o.join(sp.meet(h));
        }
        rest = tail;
        p_rest = p_tail;
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive_sliding(y: &[f64], w: usize) -> Vec<f64> {
        (0..y.len())
            .map(|k| {
                y.iter()
                    .skip(k)
                    .take(w)
                    .copied()
                    .fold(f64::INFINITY, f64::min)
            })
            .collect()
    }

    #[test]
    fn sliding_matches_naive_for_all_widths() {
        let y: Vec<f64> = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0, 5.0, 3.0, 5.0]
            .into_iter()
            .collect();
        for len in 0..=y.len() {
            let y = y.get(..len).unwrap_or(&[]);
            for w in 1..=len + 2 {
                assert_eq!(
                    sliding(y, w, f64::meet),
                    naive_sliding(y, w),
                    "len {len} w {w}"
                );
            }
        }
    }

    fn naive_until(p: &[f64], q: &[f64], lo: usize, hi: Option<usize>) -> Vec<f64> {
        let n = p.len();
        (0..n)
            .map(|i| {
                let last = hi.map_or(n - 1, |hi| (i + hi).min(n - 1));
                (i + lo..=last)
                    .map(|t| {
                        let inner = p[i..t].iter().copied().fold(f64::INFINITY, f64::min);
                        q[t].min(inner)
                    })
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .collect()
    }

    proptest::proptest! {
        /// Long signals and wide windows (many blocks, partial last blocks, windows wider
        /// than the signal), which the formula-level properties reach less often.
        #[test]
        fn sliding_and_until_match_naive(
            y in proptest::collection::vec(-50i32..50, 0..300),
            z in proptest::collection::vec(-50i32..50, 300),
            w in 1usize..120,
            lo in 0usize..40,
            end in proptest::bool::weighted(0.2),
        ) {
            let y: Vec<f64> = y.into_iter().map(f64::from).collect();
            proptest::prop_assert_eq!(sliding(&y, w, f64::meet), naive_sliding(&y, w));
            let q: Vec<f64> = z.into_iter().take(y.len()).map(f64::from).collect();
            let hi = (!end).then_some(lo + w - 1);
            proptest::prop_assert_eq!(until(&y, q.clone(), lo, hi), naive_until(&y, &q, lo, hi));
        }
    }

    #[test]
    fn empty_window_is_identity() {
        let x = [1.0, 2.0, 3.0];
        assert_eq!(
            future_window(x.to_vec(), 2, Some(5), Fold::Meet),
            vec![3.0, f64::INFINITY, f64::INFINITY]
        );
        assert_eq!(
            future_window(x.to_vec(), 1, None, Fold::Join),
            vec![3.0, 3.0, f64::NEG_INFINITY]
        );
    }
}
