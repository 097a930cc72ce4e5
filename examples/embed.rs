//! The controller embedded in the user's own loop: the two-zone building of
//! docs/case-two-zones.md for 24 hours (the plant simulated here), then the monitor on the
//! log. `cargo run --release --example embed`
use stlc::mpc::CostSettings;
use stlc::plant::{DisturbanceSeries, Plant};
use stlc::{CheckOptions, LinearModel, Measurement, Mpc, MpcSettings, Trace};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let file = |p: &str| format!("{}/{p}", env!("CARGO_MANIFEST_DIR"));
    let spec = stlc::check_file(file("specs/two_zones.stl"), &CheckOptions::default())?;
    let model = LinearModel::load(file("models/two_zones.toml"))?;
    let cost = CostSettings::quadratic(
        &[("t1", 1.0, 21.0), ("t2", 1.0, 21.0)],
        &[("q1", 0.01), ("q2", 0.01)],
    );
    let settings = MpcSettings {
        horizon: 12,
        cost,
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(&spec, &model, settings)?; // open-ended: no `end`
    let plant = Plant::load(&file("plants/two-zones.toml"))?;
    let weather = DisturbanceSeries::load(file("data/outside_24h.csv").as_ref(), &["t_out"])?;
    let (h, np) = (spec.period_s, mpc.settings().horizon);
    let mut x = vec![16.0, 17.0];
    let mut log: Vec<[f64; 5]> = Vec::new(); // q1, q2, t1, t2, t_out
    for k in 0..144 {
        let forecast = weather.samples(k as usize, np, h)?;
        let measurement = Measurement {
            state: x.clone(),
            forecast: vec![forecast.iter().map(|w| w[0]).collect()],
        };
        let decision = mpc.plan(k, &measurement)?;
        let u = decision.inputs().ok_or("no plan at this sample")?;
        let w = weather.at(f64::from(k) * h)?;
        log.push([u[0], u[1], x[0], x[1], w[0]]);
        x = plant.step_signals(&x, &u, &w, h)?.x;
    }
    let signal = |j: usize, n: &str| {
        let id = spec.signals.iter().position(|s| s.name == n)?;
        Some((
            stlc::hir::SignalId(id as u32),
            log.iter().map(|r| r[j]).collect(),
        ))
    };
    let names = ["q1", "q2", "t1", "t2", "t_out"];
    let trace = Trace::new(names.iter().enumerate().filter_map(|(j, n)| signal(j, n)))?;
    for r in &spec.requirements {
        let rho = stlc::robustness(&spec, r.formula, &trace)?;
        let judged = &rho[..rho.len() - 12]; // `warm_up` looks 2 h (12 samples) ahead
        let worst = judged.iter().copied().fold(f64::INFINITY, f64::min);
        println!("{:<14} min robustness {worst:+.6}", r.name);
    }
    Ok(())
}
