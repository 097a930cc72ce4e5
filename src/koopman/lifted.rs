//! The lifted rows of a fit: which transitions it uses ([`usable_transitions`]) and their
//! liftings over a dictionary ([`Lifter`]), row-major for the factorisations of
//! `regression.rs` ([`LiftedRows`]) and column-major for the products of `gram.rs`
//! ([`LiftedColumns`]), straight into the buffers the regressions of `edmd.rs` take.

use super::data::Transitions;
use super::dictionary::{Dictionary, PreparedLift};
use super::error::KoopmanError;
use super::gram::Chunk;
use super::samples::{SampleRows, consecutive};
use nalgebra::DMatrix;

/// The transitions the regression uses: all of them without delays; with a delay of `depth`,
/// those with `depth` predecessors in their episode (the first `depth` of every episode have
/// no such past and are left out).
pub(super) fn usable_transitions(depth: usize, data: &Transitions) -> Vec<usize> {
    if depth == 0 {
        // Every transition: the list written at once, without a look at the episodes.
        return (0..data.episode.len()).collect();
    }
    let mut start = 0;
    let mut usable = Vec::with_capacity(data.len());
    for (k, e) in data.episode.iter().enumerate() {
        if k > 0 && data.episode.get(k - 1) != Some(e) {
            start = k;
        }
        if k - start >= depth {
            usable.push(k);
        }
    }
    usable
}

/// The sizes of a fit: observables, inputs, disturbances and measured states.
#[derive(Clone, Copy)]
pub(super) struct Sizes {
    pub(super) observables: usize,
    pub(super) inputs: usize,
    pub(super) disturbances: usize,
    pub(super) states: usize,
}

impl Sizes {
    /// Columns of the dynamics regressor `[X_lift; U; W]^T`.
    pub(super) fn regressors(&self) -> usize {
        self.observables + self.inputs + self.disturbances
    }

    /// Columns of the targets `[X'_lift; X]^T`.
    pub(super) fn targets(&self) -> usize {
        self.observables + self.states
    }
}

/// The lifted rows of some transitions, row-major (one row per transition): the regressors
/// `[z0, u, w]` (`[X_lift; U; W]^T`, columns in that order: for the paper's one input and
/// one disturbance the regressor of eq. 11, entry for entry) and the targets `[z1, x0]`
/// (`[X'_lift; X]^T`).
#[derive(Default)]
pub(super) struct LiftedRows {
    pub(super) regressors: Vec<f64>,
    pub(super) targets: Vec<f64>,
    /// The lifting's scratch ([`PreparedLift::table_len`] values).
    pub(super) table: Vec<f64>,
}

impl LiftedRows {
    /// Both as column-major matrices, for the factorisations of whole matrices.
    pub(super) fn matrices(&self, sizes: Sizes) -> (DMatrix<f64>, DMatrix<f64>) {
        let rows = self.regressors.len() / sizes.regressors().max(1);
        (
            DMatrix::from_row_slice(rows, sizes.regressors(), &self.regressors),
            DMatrix::from_row_slice(rows, sizes.targets(), &self.targets),
        )
    }
}

/// The lifted samples of a chunk by column, as the normal-equations route multiplies them
/// ([`Chunk`]): the regressors `[z0, u, w]`, then the targets `[z1]` and, where the output
/// regression is fitted ([`Lifter::columns_into`]'s `with_states`), `x0`; every column the
/// chunk's `rows` values. Reused from chunk to chunk by one thread, so it stays in its
/// core's cache and its pages are faulted in once.
#[derive(Default)]
pub(super) struct LiftedColumns {
    /// Column after column.
    pub(super) values: Vec<f64>,
    /// Samples of the chunk.
    pub(super) rows: usize,
    /// The lifting's working memory.
    scratch: Scratch,
}

/// The working memory of lifting a chunk, reused from chunk to chunk.
#[derive(Default)]
pub(super) struct Scratch {
    /// The lifting's table ([`PreparedLift::table_len`] values, or that many columns).
    table: Vec<f64>,
    /// One lifted state, or a chunk's states as columns.
    lifted: Vec<f64>,
    /// The chunk's positions whose successor is lifted ([`Lifter::successor_breaks`]).
    breaks: Vec<usize>,
}

impl LiftedColumns {
    /// The chunk for the products, `regressors` leading columns.
    pub(super) fn chunk(&self, regressors: usize) -> Chunk<'_> {
        Chunk {
            values: &self.values,
            rows: self.rows,
            regressors,
        }
    }
}

/// Where more than one successor in this many ends its episode (independent transitions),
/// a chunk's successors are all lifted a column at a time rather than copied from the next
/// sample and lifted one at a time where that breaks: the copies are the cheaper where most
/// episodes continue, a lifting one row at a time the dearer where few do. A threshold
/// between the two cases, not tuned: a log's chunk has one or two ends, a transition file's
/// has one per row.
const COLUMNWISE_SUCCESSORS: usize = 8;

/// Rows of a chunk compared at once in the search for successor breaks
/// ([`Lifter::successor_breaks`]): a log's episodes are far longer, so most groups have none.
/// Not tuned.
const BREAK_GROUP_ROWS: usize = 16;

/// Writes `values` into row `row` of the column-major `columns` (`rows` values a column).
fn scatter<'v>(
    columns: &mut [f64],
    rows: usize,
    row: usize,
    values: impl Iterator<Item = &'v f64>,
) {
    for (slot, v) in columns
        .iter_mut()
        .skip(row)
        .step_by(rows.max(1))
        .zip(values)
    {
        *slot = *v;
    }
}

/// Lifts the transitions of the data over a dictionary, straight into the rows the
/// regressions take, without allocating per transition.
pub(super) struct Lifter<'a> {
    pub(super) dictionary: PreparedLift<'a>,
    /// Where each state is an observable, if every one is
    /// ([`super::dictionary::Dictionary::state_observables`]).
    pub(super) state_observables: Option<Vec<usize>>,
    /// Whether lifting costs more than a few products a sample (radial basis functions).
    pub(super) expensive: bool,
    pub(super) data: &'a Transitions<'a>,
    pub(super) sizes: Sizes,
}

impl<'a> Lifter<'a> {
    /// The lifter of `dictionary` over `data`, with the regression's `sizes`.
    pub(super) fn new(dictionary: &'a Dictionary, data: &'a Transitions<'a>, sizes: Sizes) -> Self {
        Lifter {
            dictionary: PreparedLift::new(dictionary),
            state_observables: dictionary.state_observables(),
            expensive: dictionary.rbf.is_some(),
            data,
            sizes,
        }
    }
}

impl Lifter<'_> {
    /// `psi` of the state before transition `k` into `out`. With delays, `k` has `depth`
    /// predecessors in its episode ([`usable_transitions`]): `j + 1` periods before `x0[k]`
    /// are `x0[k - 1 - j]` and `u[k - 1 - j]`.
    fn before(&self, k: usize, table: &mut [f64], out: &mut [f64]) -> Result<(), KoopmanError> {
        let data = self.data;
        let ago = |j: usize| k.checked_sub(j + 1);
        self.dictionary.lift_into(
            self.state(&data.x0, k)?,
            |j| ago(j).and_then(|i| data.x0.get(i)),
            |j| ago(j).and_then(|i| data.u.get(i)),
            table,
            out,
        )
    }

    /// `psi` of the state after transition `k`: its past starts at `x0[k]`, `u[k]`.
    fn after(&self, k: usize, table: &mut [f64], out: &mut [f64]) -> Result<(), KoopmanError> {
        let data = self.data;
        let ago = |j: usize| k.checked_sub(j);
        self.dictionary.lift_into(
            self.state(&data.x1, k)?,
            |j| ago(j).and_then(|i| data.x0.get(i)),
            |j| ago(j).and_then(|i| data.u.get(i)),
            table,
            out,
        )
    }

    fn state<'v>(&self, states: &'v SampleRows, k: usize) -> Result<&'v [f64], KoopmanError> {
        states.get(k).ok_or(KoopmanError::StateLength {
            expected: self.sizes.states,
            got: 0,
        })
    }

    /// The rows of `transitions` (increasing). Where transition `k + 1` continues `k`'s
    /// episode from the very state `k` ended in (a log's consecutive rows), `k`'s lifted
    /// successor is `k + 1`'s lifted state, copied rather than lifted again: the same function
    /// of the same values (with delays, of the same past too), so the same bits, for half
    /// the lifting.
    pub(super) fn rows(&self, transitions: &[usize]) -> Result<LiftedRows, KoopmanError> {
        let mut rows = LiftedRows::default();
        self.rows_into(transitions, &mut rows)?;
        Ok(rows)
    }

    /// [`Lifter::rows`] into `out`, reusing its memory: a chunk's rows are lifted into the
    /// buffers of the chunk before, still in the core's cache, rather than into fresh pages.
    pub(super) fn rows_into(
        &self,
        transitions: &[usize],
        out: &mut LiftedRows,
    ) -> Result<(), KoopmanError> {
        let sizes = self.sizes;
        let (m, t, big_n) = (sizes.regressors(), sizes.targets(), sizes.observables);
        let data = self.data;
        let LiftedRows {
            regressors,
            targets,
            table,
        } = out;
        table.resize(self.dictionary.table_len(), 0.0);
        regressors.clear();
        regressors.resize(transitions.len() * m, 0.0);
        targets.clear();
        targets.resize(transitions.len() * t, 0.0);
        for (row, &k) in regressors.chunks_exact_mut(m).zip(transitions) {
            let (z0, signals) = row.split_at_mut(big_n);
            self.before(k, table, z0)?;
            let inputs = data.u.get(k).into_iter().flatten();
            let disturbances = data.w.get(k).into_iter().flatten();
            for (slot, v) in signals.iter_mut().zip(inputs.chain(disturbances)) {
                *slot = *v;
            }
        }
        for (i, (row, &k)) in targets.chunks_exact_mut(t).zip(transitions).enumerate() {
            let (z1, state) = row.split_at_mut(big_n);
            let continues = transitions.get(i + 1) == Some(&(k + 1))
                && data.episode.get(k + 1) == data.episode.get(k)
                && data
                    .x0
                    .get(k + 1)
                    .is_some_and(|next| Some(next) == data.x1.get(k));
            let next_z0 = regressors
                .get((i + 1) * m..(i + 1) * m + big_n)
                .filter(|_| continues);
            match next_z0 {
                Some(lifted) => z1.copy_from_slice(lifted),
                None => self.after(k, table, z1)?,
            }
            for (slot, v) in state.iter_mut().zip(data.x0.get(k).into_iter().flatten()) {
                *slot = *v;
            }
        }
        Ok(())
    }

    /// The rows of `transitions` (increasing) into `out`, column by column ([`LiftedColumns`]),
    /// with the states `x0` among the targets `with_states`.
    pub(super) fn columns_into(
        &self,
        transitions: &[usize],
        with_states: bool,
        out: &mut LiftedColumns,
    ) -> Result<(), KoopmanError> {
        let sizes = self.sizes;
        let (m, big_n) = (sizes.regressors(), sizes.observables);
        let rows = transitions.len();
        let data = self.data;
        let LiftedColumns {
            values,
            rows: count,
            scratch,
        } = out;
        *count = rows;
        // Every value is written below, so the buffer is not cleared first.
        values.resize((m + self.target_columns(with_states)) * rows, 0.0);
        let (z, targets) = values.split_at_mut(m * rows);
        let (z0, signals) = z.split_at_mut(big_n * rows);
        if self.dictionary.columnwise() {
            let Scratch { table, lifted, .. } = &mut *scratch;
            self.lift_columns_of(&data.x0, transitions, (lifted, table), z0)?;
        } else {
            let Scratch { table, lifted, .. } = &mut *scratch;
            table.resize(self.dictionary.table_len(), 0.0);
            lifted.resize(big_n, 0.0);
            for (i, &k) in transitions.iter().enumerate() {
                self.before(k, table, lifted)?;
                scatter(z0, rows, i, lifted.iter());
            }
        }
        let (inputs, disturbances) = signals.split_at_mut((sizes.inputs * rows).min(signals.len()));
        data.u.columns_into(transitions, rows, inputs);
        data.w.columns_into(transitions, rows, disturbances);
        self.targets_into(transitions, with_states, z, (targets, scratch))
    }

    /// The states `states[k]` of `transitions` lifted a column at a time into `out`
    /// ([`PreparedLift::lift_columns`]), read as columns into `scratch` first.
    fn lift_columns_of(
        &self,
        states: &SampleRows,
        transitions: &[usize],
        (scratch, table): (&mut Vec<f64>, &mut Vec<f64>),
        out: &mut [f64],
    ) -> Result<(), KoopmanError> {
        let rows = transitions.len();
        let len = self.sizes.states * rows.max(1);
        scratch.resize(len, 0.0);
        let columns = scratch.get_mut(..len).unwrap_or_default();
        states.columns_into(transitions, rows, columns);
        self.dictionary.lift_columns(rows, columns, table, out)
    }

    /// Target columns: the observables, and the states `with_states`.
    fn target_columns(&self, with_states: bool) -> usize {
        self.sizes.observables + if with_states { self.sizes.states } else { 0 }
    }

    /// The targets of `transitions` into `out`, given their regressors `z` (column-major, as
    /// [`Lifter::columns_into`] wrote them, kept from an earlier pass); `out`'s regressor
    /// columns are left unwritten, and its targets follow them as in [`Chunk`].
    pub(super) fn targets_of(
        &self,
        transitions: &[usize],
        with_states: bool,
        z: &[f64],
        out: &mut LiftedColumns,
    ) -> Result<(), KoopmanError> {
        let rows = transitions.len();
        let m = self.sizes.regressors();
        out.rows = rows;
        out.values
            .resize((m + self.target_columns(with_states)) * rows, 0.0);
        let targets = out.values.get_mut(m * rows..).unwrap_or_default();
        self.targets_into(transitions, with_states, z, (targets, &mut out.scratch))
    }

    /// The targets of `transitions` into `targets`, given their regressors `z` (column-major,
    /// as [`Lifter::columns_into`] writes them). A successor that the next transition
    /// continues is that one's lifted state, as in [`Lifter::rows`]: by column, the lifted
    /// states shifted by one sample, copied; the others are lifted (all of them a column at a
    /// time where more than one in [`COLUMNWISE_SUCCESSORS`] ends its episode).
    fn targets_into(
        &self,
        transitions: &[usize],
        with_states: bool,
        z: &[f64],
        (targets, scratch): (&mut [f64], &mut Scratch),
    ) -> Result<(), KoopmanError> {
        let big_n = self.sizes.observables;
        let rows = transitions.len();
        let data = self.data;
        if rows == 0 {
            return Ok(());
        }
        let (z1, states) = targets.split_at_mut((big_n * rows).min(targets.len()));
        self.successor_breaks(transitions, &mut scratch.breaks);
        let Scratch {
            table,
            lifted,
            breaks,
        } = scratch;
        if self.dictionary.columnwise() && breaks.len() * COLUMNWISE_SUCCESSORS > rows {
            // Independent transitions (a transition file, `stlc.fit` from Python): every
            // successor lifted, a column at a time, to the same bits as one at a time.
            self.lift_columns_of(&data.x1, transitions, (lifted, table), z1)?;
        } else {
            table.resize(self.dictionary.table_len().max(table.len()), 0.0);
            lifted.resize(big_n, 0.0);
            for (successors, lifted_states) in z1.chunks_exact_mut(rows).zip(z.chunks_exact(rows)) {
                if let (Some(to), Some(from)) =
                    (successors.get_mut(..rows - 1), lifted_states.get(1..))
                {
                    to.copy_from_slice(from);
                }
            }
            for &i in breaks.iter() {
                if let Some(&k) = transitions.get(i) {
                    self.after(k, table, lifted)?;
                    scatter(z1, rows, i, lifted.iter());
                }
            }
        }
        if with_states {
            data.x0.columns_into(transitions, rows, states);
        }
        Ok(())
    }

    /// The positions in `transitions` whose successor is not the next position's state
    /// (into `breaks`, in order): where the next transition is not `k + 1`, starts another
    /// episode, or does not start from the very state `k` ended in; the last position always.
    /// The successors of the others are the next lifted state, copied.
    fn successor_breaks(&self, transitions: &[usize], breaks: &mut Vec<usize>) {
        breaks.clear();
        let data = self.data;
        let (Some(&first), Some(&last)) = (transitions.first(), transitions.last()) else {
            return;
        };
        let width = data.x0.width();
        let block = (width > 0 && consecutive(transitions))
            .then(|| {
                Some((
                    data.x0.block(first + 1..last + 1)?,
                    data.x1.block(first..last)?,
                    data.episode.get(first..last + 1)?,
                ))
            })
            .flatten();
        match block {
            // A log's chunk: rows compared as two shifted blocks, without a lookup a row, by
            // their bits (the same state is the same bits; a float comparison a value was a
            // branch a value, most of the chunk's look for breaks in perf): a successor
            // whose bits differ from the next state's is lifted itself, which gives the
            // same values where only the sign of a zero differs. A group of rows without a
            // break (most of them) is one comparison of its values, in a loop without a
            // branch; the rows of the others one by one.
            Some((next_states, reached, episodes)) => {
                let differ = |a: &[f64], b: &[f64]| {
                    a.iter()
                        .zip(b)
                        .fold(0, |d, (a, b)| d | (a.to_bits() ^ b.to_bits()))
                        != 0
                };
                let steps = next_states.len() / width;
                for start in (0..steps).step_by(BREAK_GROUP_ROWS) {
                    let end = (start + BREAK_GROUP_ROWS).min(steps);
                    let (Some(next), Some(reached), Some(episodes)) = (
                        next_states.get(start * width..end * width),
                        reached.get(start * width..end * width),
                        episodes.get(start..=end),
                    ) else {
                        continue;
                    };
                    let first = episodes.first().copied().unwrap_or_default();
                    let one_episode = episodes.iter().fold(0, |d, &e| d | (e ^ first)) == 0;
                    if one_episode && !differ(next, reached) {
                        continue;
                    }
                    let rows = next
                        .chunks_exact(width)
                        .zip(reached.chunks_exact(width))
                        .zip(episodes.iter().zip(episodes.iter().skip(1)));
                    for (i, ((next, end), (episode, next_episode))) in rows.enumerate() {
                        if differ(next, end) || episode != next_episode {
                            breaks.push(start + i);
                        }
                    }
                }
            }
            None => {
                let next = transitions.iter().skip(1).map(Some).chain([None]);
                for (i, (&k, next)) in transitions
                    .iter()
                    .zip(next)
                    .enumerate()
                    .take(transitions.len() - 1)
                {
                    let continues = next == Some(&(k + 1))
                        && data.episode.get(k + 1) == data.episode.get(k)
                        && data
                            .x0
                            .get(k + 1)
                            .is_some_and(|next| Some(next) == data.x1.get(k));
                    if !continues {
                        breaks.push(i);
                    }
                }
            }
        }
        breaks.push(transitions.len() - 1);
    }
}
