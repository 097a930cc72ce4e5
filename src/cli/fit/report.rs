//! What `stlc fit` prints: the fit's diagnostics, the episode design, the ridge trials and
//! (`--timings`) how long each phase took.

use std::io::Write;
use std::time::Instant;

use crate::koopman::{self, EpisodeDesign, Excitation, Predictor, RangeSource};

/// Prints the trials of `--ridge auto`.
pub(super) fn report_ridge(
    out: &mut dyn Write,
    trials: &[koopman::RidgeTrial],
) -> std::io::Result<()> {
    let shown: Vec<String> = trials
        .iter()
        .map(|t| match t.score {
            Some(s) => format!("{:e}: {s:.4e}", t.lambda),
            None => format!("{:e}: failed", t.lambda),
        })
        .collect();
    writeln!(
        out,
        "ridge auto (validation score per lambda): {}",
        shown.join(", ")
    )
}

pub(super) fn report_design(out: &mut dyn Write, d: &EpisodeDesign) -> std::io::Result<()> {
    writeln!(
        out,
        "data: {} episodes of {} periods, {} excitation (hold {}), seed {}",
        d.episodes,
        d.length,
        match d.excitation {
            Excitation::Uniform => "uniform",
            Excitation::Prbs => "prbs",
            Excitation::Steps => "steps",
            Excitation::Multisine => "multisine",
        },
        d.hold,
        d.seed
    )?;
    for r in d.states.iter().chain(&d.inputs).chain(&d.disturbances) {
        let source = match r.source {
            RangeSource::Declared => "declared",
            RangeSource::Given => "--range",
            RangeSource::Constant => "--w0",
            RangeSource::Equilibria => "equilibria over the input and disturbance ranges",
        };
        writeln!(out, "  {} in [{:.6}, {:.6}] ({source})", r.name, r.lo, r.hi)?;
    }
    Ok(())
}

pub(super) fn report(
    out: &mut dyn Write,
    p: &Predictor,
    path: &std::path::Path,
) -> std::io::Result<()> {
    writeln!(
        out,
        "{} predictor of `{}`: {} observables, period {} s -> {}",
        match p.kind {
            koopman::PredictorKind::Edmd => "EDMD",
            koopman::PredictorKind::Linearized => "linearized",
        },
        p.fit.plant,
        p.dim(),
        p.period_s(),
        path.display()
    )?;
    if let Some(op) = p
        .fit
        .operating_point
        .as_ref()
        .filter(|op| op.inputs.is_empty())
    {
        writeln!(
            out,
            "operating point: u = {:.6}, w = {}, y = {:.6} ({})",
            op.u, op.w, op.y, op.choice
        )?;
    } else if let Some(op) = &p.fit.operating_point {
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.6}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        writeln!(
            out,
            "operating point: x = [{}], inputs [{}], disturbances [{}] ({})",
            list(&op.x),
            list(&op.inputs),
            list(&op.disturbances),
            op.choice
        )?;
    }
    for (name, c) in [
        ("[X_lift; u; w]", &p.fit.dynamics),
        ("X_lift", &p.fit.output),
    ] {
        if let Some(c) = c {
            writeln!(
                out,
                "{name}: rank {}/{} (tolerance {:.3e}), condition {:.3e} row-scaled, {:.3e} raw",
                c.rank, c.rows, c.rank_tolerance, c.condition_scaled, c.condition_raw
            )?;
        }
    }
    if let Some(r) = p.fit.state_residual_rms {
        writeln!(out, "state reconstruction residual (rms): {r:.3e}")?;
    }
    if p.fit.constant_disturbance {
        writeln!(
            out,
            "note: the disturbance is constant in the data, so b_d w acts as a bias fitted at that value"
        )?;
    }
    if let Some(d) = &p.fit.excitation {
        report_design(out, d)?;
    }
    if let Some(r) = p.fit.ridge {
        writeln!(out, "ridge: {r:e}")?;
    }
    if let Some(v) = p.fit.validation.as_ref().filter(|v| !v.outputs.is_empty()) {
        writeln!(
            out,
            "validation ({} held-out episodes, {} used for training): rms and {} % quantile of the error per depth",
            v.trajectories,
            p.fit.training_episodes.unwrap_or(0),
            v.error_quantile.unwrap_or(koopman::ERROR_QUANTILE) * 100.0
        )?;
        for o in &v.outputs {
            let fmt = |x: &[f64]| {
                x.iter()
                    .map(|e| format!("{e:.3e}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            };
            writeln!(out, "  {} rms ({}): {}", o.name, o.unit, fmt(&o.rms))?;
            writeln!(out, "  {} q95 ({}): {}", o.name, o.unit, fmt(&o.quantile))?;
        }
    } else if let Some(v) = &p.fit.validation {
        writeln!(
            out,
            "validation ({} held-out trajectories of {} periods): output error 1 step rms {:.4} max {:.4}; {} steps rms {:.4} max {:.4} ({})",
            v.trajectories,
            v.steps,
            v.one_step_rms,
            v.one_step_max,
            v.horizon,
            v.horizon_rms,
            v.horizon_max,
            // The headline errors are those of the first output map (`Validation`).
            p.output_maps().first().map_or("", |o| o.unit.as_str())
        )?;
    }
    Ok(())
}

/// The phases `--timings` reports.
#[derive(Clone, Copy)]
pub(super) enum Phase {
    /// Reading, parsing or generating the data.
    Data,
    /// The fit, validation included.
    Fit,
    /// Writing the predictor file.
    Write,
}

/// Wall-clock time per [`Phase`], each lap ending the phase it names.
pub(super) struct Timings {
    last: Instant,
    seconds: [f64; 3],
}

impl Timings {
    pub(super) fn start() -> Timings {
        Timings {
            last: Instant::now(),
            seconds: [0.0; 3],
        }
    }

    pub(super) fn lap(&mut self, phase: Phase) {
        let now = Instant::now();
        if let Some(s) = self.seconds.get_mut(phase as usize) {
            *s += (now - self.last).as_secs_f64();
        }
        self.last = now;
    }

    pub(super) fn report(&self) -> String {
        let [data, fit, write] = self.seconds;
        format!(
            "timings: data {data:.4} s (read, parsed or generated), fit {fit:.4} s \
             (validation included), write {write:.4} s"
        )
    }
}
