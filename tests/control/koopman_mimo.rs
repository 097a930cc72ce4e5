//! EDMD with several inputs and disturbances: recovery of random linear systems, the
//! two-zone building fitted from its plant file and run by the MPC, designed excitations,
//! logs, the split by episode and the ridge.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use approx::assert_relative_eq;
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use stlc::koopman::{
    self, DataSource, DesignOptions, Dictionary, EpisodeDesign, Excitation, FitOptions,
    KoopmanError, LogOptions, OutputMap, Quantity, RangeSource, SignalNames, Signature,
    Transitions,
};
use stlc::mpc::{CostSettings, StepStatus};
use stlc::plant::Plant;
use stlc::{CheckOptions, LinearModel, Mpc, MpcSettings};

/// Recovery tolerance on every entry of `A`, `B` and `E` from noise-free data.
const RECOVERY_TOL: f64 = 1e-9;

fn file(p: &str) -> String {
    format!("{}/{p}", env!("CARGO_MANIFEST_DIR"))
}

fn two_zones() -> Plant {
    Plant::load(&file("plants/two-zones.toml")).unwrap()
}

fn quantities(prefix: &str, k: usize) -> Vec<Quantity> {
    (1..=k)
        .map(|i| Quantity::new(format!("{prefix}{i}"), ""))
        .collect()
}

/// A signature with `n` states, `m` inputs, `p` disturbances and no output maps.
fn signature(n: usize, m: usize, p: usize) -> Signature {
    Signature {
        name: "random".to_owned(),
        states: quantities("x", n),
        inputs: quantities("u", m),
        disturbances: quantities("w", p),
        outputs: Vec::new(),
    }
}

/// A random linear system `x+ = A x + B u + E w` with `|A|_inf <= 0.9` (stable), and noise-free
/// transitions of it from states and signals uniform in [-1, 1].
fn system() -> impl Strategy<Value = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, Vec<f64>)> {
    (1usize..=4, 1usize..=3, 0usize..=2).prop_flat_map(|(n, m, p)| {
        let k = 4 * (n + m + p) + 10;
        (
            proptest::collection::vec(-1.0..1.0f64, n * n),
            proptest::collection::vec(-2.0..2.0f64, n * m),
            proptest::collection::vec(-2.0..2.0f64, n * p),
            proptest::collection::vec(-1.0..1.0f64, k * (n + m + p)),
        )
            .prop_map(move |(a, b, e, draws)| {
                let a = DMatrix::from_row_slice(n, n, &a);
                // Scaled to a row-sum norm of at most 0.9: every eigenvalue inside 0.9.
                let norm = a.row_iter().map(|r| r.abs().sum()).fold(0.0, f64::max);
                let a = a * (0.9 / norm.max(0.9));
                (
                    a,
                    DMatrix::from_row_slice(n, m, &b),
                    DMatrix::from_row_slice(n, p, &e),
                    draws,
                )
            })
    })
}

fn transitions(
    sig: &Signature,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    e: &DMatrix<f64>,
    draws: &[f64],
) -> Transitions<'static> {
    let (n, m, p) = (a.nrows(), b.ncols(), e.ncols());
    let mut data = Transitions::new(sig.names());
    for (k, row) in draws.chunks_exact(n + m + p).enumerate() {
        let x = DVector::from_column_slice(&row[..n]);
        let u = DVector::from_column_slice(&row[n..n + m]);
        let w = DVector::from_column_slice(&row[n + m..]);
        let x1 = a * &x + b * &u + e * &w;
        data.push(x.as_slice(), u.as_slice(), w.as_slice(), x1.as_slice(), k)
            .unwrap();
    }
    data
}

/// A fit by the normal equations whose last chunk is a few samples (20 483 transitions: the
/// last block of 4096 has 3) over 16 states and 2 inputs (34 x 18 products): nalgebra's
/// product of such a chunk wrote past the end of the Gram matrix (`gram::uses_gemm`; in a
/// debug build its unchecked write panics). The fit must come out whole and exact.
#[test]
fn a_large_fit_ending_in_a_chunk_of_three_samples_recovers_the_system() {
    let (n, m) = (16, 2);
    let samples = 20_483;
    assert_eq!(samples % 4096 % 256, 3);
    let a = DMatrix::from_fn(n, n, |i, j| match i.abs_diff(j) {
        0 => 0.5,
        1 => 0.2,
        _ => 0.0,
    });
    let b = DMatrix::from_fn(n, m, |i, j| 0.1 * (i + 2 * j) as f64 / n as f64 - 0.05);
    let e = DMatrix::zeros(n, 0);
    let mut seed = 0.618_f64;
    let draws: Vec<f64> = (0..samples * (n + m))
        .map(|_| {
            seed = (seed * 9301.0 + 0.2113).fract();
            2.0 * seed - 1.0
        })
        .collect();
    let sig = signature(n, m, 0);
    let data = transitions(&sig, &a, &b, &e, &draws);
    let pred = koopman::fit_edmd(sig, &Dictionary::identity(n), &data, 1.0).unwrap();
    assert_eq!(pred.fit.samples, samples);
    assert!((pred.a() - &a).amax() < 1e-9, "{}", (pred.a() - &a).amax());
    assert!((pred.b() - &b).amax() < 1e-9, "{}", (pred.b() - &b).amax());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// For random stable linear systems (1-4 states, 1-3 inputs, 0-2 disturbances), EDMD with
    /// the identity dictionary on noise-free data recovers `A`, `B` and `E`.
    #[test]
    fn identity_edmd_recovers_random_linear_systems((a, b, e, draws) in system()) {
        let (n, m, p) = (a.nrows(), b.ncols(), e.ncols());
        let sig = signature(n, m, p);
        let data = transitions(&sig, &a, &b, &e, &draws);
        let pred = koopman::fit_edmd(&sig, &Dictionary::identity(n), &data, 1.0).unwrap();
        prop_assert!((pred.a() - &a).amax() < RECOVERY_TOL, "A: {}", (pred.a() - &a).amax());
        prop_assert_eq!(pred.b().shape(), (n, m));
        prop_assert!((pred.b() - &b).amax() < RECOVERY_TOL, "B: {}", (pred.b() - &b).amax());
        prop_assert_eq!(pred.e().shape(), (n, p));
        if p > 0 {
            prop_assert!((pred.e() - &e).amax() < RECOVERY_TOL, "E: {}", (pred.e() - &e).amax());
        }
        // One step of the predictor is the system's.
        let x = &draws[..n];
        let (u, w) = (&draws[n..n + m], &draws[n + m..n + m + p]);
        let z = pred.lift(x).unwrap();
        let next = pred.step(&z, u, w).unwrap();
        let truth = &a * DVector::from_column_slice(x)
            + &b * DVector::from_column_slice(u)
            + &e * DVector::from_column_slice(w);
        prop_assert!((pred.states_of(&next) - truth).amax() < RECOVERY_TOL);
        // And the file keeps every column.
        let back = koopman::Predictor::from_json(&pred.to_json().unwrap(), "p.json").unwrap();
        prop_assert_eq!(back, pred);
    }
}

#[test]
fn step_refuses_signal_vectors_of_the_wrong_length() {
    let sig = signature(2, 2, 1);
    let a = DMatrix::identity(2, 2) * 0.5;
    let b = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
    let e = DMatrix::from_row_slice(2, 1, &[0.1, 0.2]);
    let draws: Vec<f64> = (0..100)
        .map(|i| ((i * 37) % 101) as f64 / 50.0 - 1.0)
        .collect();
    let data = transitions(&sig, &a, &b, &e, &draws);
    let pred = koopman::fit_edmd(&sig, &Dictionary::identity(2), &data, 1.0).unwrap();
    let z = pred.lift(&[1.0, 2.0]).unwrap();
    assert!(matches!(
        pred.step(&z, &[1.0], &[0.0]),
        Err(KoopmanError::Data(koopman::DataError::SignalLength {
            expected: 2,
            got: 1,
            ..
        }))
    ));
    assert!(matches!(
        pred.step(&DVector::zeros(3), &[1.0, 1.0], &[0.0]),
        Err(KoopmanError::StateLength { .. })
    ));
    // Data over other signals than the signature's are refused by name.
    let other = signature(2, 1, 1);
    assert!(matches!(
        koopman::fit_edmd(&other, &Dictionary::identity(2), &data, 1.0),
        Err(KoopmanError::Data(koopman::DataError::DataSignals { .. }))
    ));
}

fn design(excitation: Excitation, period_s: f64) -> EpisodeDesign {
    let mut opts = DesignOptions::new(excitation, 3, period_s);
    opts.episodes = 20;
    opts.length = 30;
    EpisodeDesign::for_plant(&two_zones(), &opts).unwrap()
}

#[test]
fn the_two_zone_building_is_recovered_from_its_plant_file() {
    // The LTI plant integrated (tolerance 1e-7) against its exact ZOH sampling.
    let model = LinearModel::load(file("models/two_zones.toml")).unwrap();
    let mut opts = FitOptions::new(
        Dictionary::identity(2),
        DataSource::Episodes(design(Excitation::Prbs, 600.0)),
    );
    opts.holdout = Some(0.25);
    let pred = koopman::fit(&two_zones(), &opts).unwrap();
    let m = model.matrices();
    assert_eq!(pred.b().shape(), (2, 2));
    assert_eq!(pred.e().shape(), (2, 1));
    for (fit, exact) in [(pred.a(), &m.a), (pred.b(), &m.b), (pred.e(), &m.e)] {
        assert!((fit - exact).amax() < 1e-6, "{fit} vs {exact}");
    }
    assert_eq!(pred.model().signals().inputs, model.signals().inputs);
    // Validated on the held-out quarter of the episodes, per output and depth.
    let v = pred.fit.validation.as_ref().unwrap();
    assert_eq!(v.trajectories, 5);
    assert_eq!(pred.fit.training_episodes, Some(15));
    let names: Vec<&str> = v.outputs.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["t1", "t2"]);
    for o in &v.outputs {
        assert_eq!(o.rms.len(), koopman::VALIDATION_HORIZON);
        assert_eq!(o.quantile.len(), koopman::VALIDATION_HORIZON);
        assert!(o.rms.iter().all(|e| *e < 1e-5), "{o:?}");
    }
    assert_eq!(v.error_quantiles, v.outputs[0].quantile);
    // Two outputs that are states: the model's outputs are the states, once each.
    let outputs: Vec<&str> = pred
        .model()
        .signals()
        .outputs
        .iter()
        .map(|q| q.name.as_str())
        .collect();
    assert_eq!(outputs, ["t1", "t2"]);
}

#[test]
fn a_quadratic_two_zone_predictor_runs_the_mpc_on_the_plant() {
    let mut opts = FitOptions::new(
        Dictionary::up_to_degree(2, 2),
        DataSource::Episodes(design(Excitation::Steps, 600.0)),
    );
    opts.holdout = Some(0.2);
    let pred = koopman::fit(&two_zones(), &opts).unwrap();
    let text = pred.to_json().unwrap();
    let pred = koopman::Predictor::from_json(&text, "p.json").unwrap();
    let spec = stlc::check_file(file("specs/two_zones.stl"), &CheckOptions::default()).unwrap();
    let settings = MpcSettings {
        horizon: 12,
        cost: CostSettings::quadratic(
            &[("t1", 1.0, 21.0), ("t2", 1.0, 21.0)],
            &[("q1", 0.01), ("q2", 0.01)],
        ),
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(&spec, &pred, settings).unwrap();
    let plant = two_zones();
    let weather =
        stlc::plant::DisturbanceSeries::load(file("data/outside_24h.csv").as_ref(), &["t_out"])
            .unwrap();
    let trace =
        stlc::experiment::run_closed_loop(&mut mpc, &plant, &[16.0, 17.0], &weather, 36, &mut ())
            .unwrap()
            .trace;
    assert_eq!(trace.applied_steps(), 36);
    assert!(
        trace
            .steps
            .iter()
            .filter(|s| s.applied())
            .all(|s| s.status == StepStatus::Optimal),
        "every step optimal"
    );
    let verdicts = stlc::experiment::verify(mpc.spec(), &trace, true).unwrap();
    for v in &verdicts {
        assert!(v.satisfied && v.robustness >= 0.0, "{}: {v:?}", v.name);
    }
}

#[test]
fn excitation_designs_stay_in_the_declared_ranges() {
    for excitation in [
        Excitation::Uniform,
        Excitation::Prbs,
        Excitation::Steps,
        Excitation::Multisine,
    ] {
        let d = design(excitation, 600.0);
        assert_eq!(d.inputs[0].source, RangeSource::Declared);
        assert_eq!(d.states[0].source, RangeSource::Equilibria);
        let data = koopman::generate_episodes(&two_zones(), &d).unwrap();
        assert_eq!(data.len(), 20 * 30);
        assert_eq!(data.episodes(), 20);
        assert!(data.u.iter().flatten().all(|u| (0.0..=4.0).contains(u)));
        // Seeded: the same design gives the same data.
        assert_eq!(koopman::generate_episodes(&two_zones(), &d).unwrap(), data);
        // Within an episode each transition starts where the last ended.
        for k in 1..data.len() {
            if data.episode[k] == data.episode[k - 1] {
                assert_eq!(data.x0.get(k).unwrap(), data.x1.get(k - 1).unwrap());
            }
        }
        let u1: Vec<f64> = data.u.iter().take(30).map(|u| u[0]).collect();
        match excitation {
            Excitation::Prbs => assert!(u1.iter().all(|u| *u == 0.0 || *u == 4.0)),
            Excitation::Steps => {
                for chunk in u1.chunks(koopman::DEFAULT_HOLD) {
                    assert!(chunk.iter().all(|u| *u == chunk[0]), "{chunk:?}");
                }
            }
            _ => {}
        }
    }
}

#[test]
fn a_log_round_trips_and_fits_like_its_transitions() {
    let plant = two_zones();
    let d = design(Excitation::Steps, 600.0);
    let data = koopman::generate_episodes(&plant, &d).unwrap();
    let mut text = Vec::new();
    koopman::write_log(&mut text, &data, 600.0).unwrap();
    let log = koopman::read_data_from(&text, "log.csv", &plant, &LogOptions::default()).unwrap();
    assert_eq!(log.period_s, Some(600.0));
    assert_eq!(log.data.len(), data.len());
    assert_eq!(log.data.episodes(), 20);
    for (a, b) in log.data.x1.iter().flatten().zip(data.x1.iter().flatten()) {
        assert_relative_eq!(*a, *b, max_relative = 1e-15);
    }
    // The columns may come in any order, and extra columns are ignored.
    let shuffled = "note,q2,t_out,t2,q1,t1\na,1,5,20,2,21\nb,1,5,20.5,2,21.5\n";
    let log = koopman::read_data_from(shuffled.as_bytes(), "s.csv", &plant, &LogOptions::default())
        .unwrap();
    assert_eq!(log.data.x0.to_rows(), vec![vec![21.0, 20.0]]);
    assert_eq!(log.data.u.to_rows(), vec![vec![2.0, 1.0]]);
    assert_eq!(log.data.x1.to_rows(), vec![vec![21.5, 20.5]]);
}

#[test]
fn ridge_regularises_a_singular_fit() {
    let sig = signature(2, 1, 0);
    let mut data = Transitions::new(sig.names());
    // x2 = 2 x1 everywhere: the identity dictionary is rank deficient.
    for k in 0..40 {
        let x = k as f64 / 10.0;
        let u = ((k * 7) % 5) as f64;
        data.push(
            vec![x, 2.0 * x],
            vec![u],
            Vec::new(),
            vec![0.5 * x + u, x + 2.0 * u],
            k,
        )
        .unwrap();
    }
    // The error names the rows the data cannot tell apart.
    assert!(matches!(
        koopman::fit_edmd(&sig, &Dictionary::identity(2), &data, 1.0),
        Err(KoopmanError::RankDeficient { suspect, .. }) if suspect == "x1" || suspect == "x2"
    ));
    // An input logged as 0 throughout is named before any SVD, as the row at fault.
    let mut idle = data.clone();
    for (x0, u) in idle.x0.iter_mut().zip(idle.u.iter_mut()) {
        x0[1] = x0[0] * x0[0];
        u[0] = 0.0;
    }
    assert!(matches!(
        koopman::fit_edmd(&sig, &Dictionary::identity(2), &idle, 1.0),
        Err(KoopmanError::ZeroRow { row, .. }) if row == "u1"
    ));
    let ridge = koopman::fit_edmd_with(&sig, &Dictionary::identity(2), &data, 1.0, Some(1e-8));
    let ridge = ridge.err().map_or(Ok(()), |e| match e {
        // The output regression C = X pinv(X_lift) stays plain and is singular here too.
        KoopmanError::RankDeficient {
            matrix: koopman::Regression::Output,
            ..
        } => Ok(()),
        e => Err(e),
    });
    assert!(ridge.is_ok(), "{ridge:?}");
    // On full-rank data a ridge of 0 is plain least squares, bit for bit, and a positive
    // one trades training residual for smaller (scaled) coefficients.
    let full =
        koopman::generate_episodes(&two_zones(), &design(Excitation::Uniform, 600.0)).unwrap();
    let p = two_zones();
    let plain = koopman::fit_edmd(&p, &Dictionary::identity(2), &full, 600.0).unwrap();
    let zero =
        koopman::fit_edmd_with(&p, &Dictionary::identity(2), &full, 600.0, Some(0.0)).unwrap();
    assert_eq!(plain.a(), zero.a());
    let shrunk =
        koopman::fit_edmd_with(&p, &Dictionary::identity(2), &full, 600.0, Some(1e-2)).unwrap();
    let residual = |p: &koopman::Predictor| p.fit.lifted_residual_rms.unwrap();
    assert!(residual(&shrunk) > residual(&plain));
    assert_eq!(shrunk.fit.ridge, Some(1e-2));
    assert!(matches!(
        koopman::fit_edmd_with(&p, &Dictionary::identity(2), &full, 600.0, Some(-1.0)),
        Err(KoopmanError::Data(koopman::DataError::BadRidge { .. }))
    ));
}

#[test]
fn an_output_named_like_a_state_must_be_that_state() {
    let mut sig = signature(2, 1, 0);
    sig.outputs = vec![OutputMap {
        name: "x1".to_owned(),
        unit: String::new(),
        coefficients: vec![0.5, 0.5],
        feedthrough: Vec::new(),
    }];
    let a = DMatrix::identity(2, 2) * 0.5;
    let b = DMatrix::from_row_slice(2, 1, &[1.0, 0.5]);
    let e = DMatrix::zeros(2, 0);
    let draws: Vec<f64> = (0..60)
        .map(|i| ((i * 37) % 101) as f64 / 50.0 - 1.0)
        .collect();
    let data = transitions(&sig, &a, &b, &e, &draws);
    assert!(matches!(
        koopman::fit_edmd(&sig, &Dictionary::identity(2), &data, 1.0),
        Err(KoopmanError::Data(koopman::DataError::OutputName { .. }))
    ));
    assert_eq!(SignalNames::of(&two_zones()).inputs, ["q1", "q2"]);
}

#[test]
fn radial_basis_observables_are_placed_on_the_data_and_saved() {
    let plant = two_zones();
    let names: Vec<String> = vec!["t1".into(), "t2".into()];
    let data = koopman::generate_episodes(&plant, &design(Excitation::Steps, 600.0)).unwrap();
    for (spec, kind) in [
        ("tps:6", koopman::RbfKind::ThinPlate),
        ("degree:1+gauss:6", koopman::RbfKind::Gaussian),
    ] {
        let d = Dictionary::from_spec(spec, &names).unwrap();
        // The states stay observables, then the functions.
        assert_eq!(d.observables, Dictionary::identity(2).observables);
        assert_eq!(d.len(), 8);
        assert!(d.lift(&[20.0, 19.0]).is_err(), "no centres yet");
        let placed = d.placed(&data.x0).unwrap();
        assert_eq!(placed, d.placed(&data.x0).unwrap(), "seeded");
        let rbf = placed.rbf.as_ref().unwrap();
        assert_eq!(rbf.kind, kind);
        assert_eq!(rbf.centers.len(), 6);
        let z = placed.lift(&rbf.centers[0]).unwrap();
        assert_eq!(z.len(), 8);
        // At its own centre a thin-plate spline is 0 and a Gaussian 1.
        let at_centre = z[2];
        match kind {
            koopman::RbfKind::ThinPlate => assert_eq!(at_centre, 0.0),
            koopman::RbfKind::Gaussian => assert_eq!(at_centre, 1.0),
        }
        let pred = koopman::fit_edmd(&plant, &d, &data, 600.0).unwrap();
        assert_eq!(pred.dim(), 8);
        assert_eq!(pred.observables(), &placed);
        let back = koopman::Predictor::from_json(&pred.to_json().unwrap(), "p.json").unwrap();
        assert_eq!(back, pred);
        assert_eq!(
            back.lift(&[20.0, 19.0]).unwrap(),
            pred.lift(&[20.0, 19.0]).unwrap()
        );
    }
    for bad in ["tps:0", "gauss:x", "degree:1+rbf:3", "tps:501"] {
        assert!(
            matches!(
                Dictionary::from_spec(bad, &names),
                Err(KoopmanError::DictionarySpec { .. })
            ),
            "{bad}"
        );
    }
}

#[test]
fn delay_observables_recover_an_input_delay() {
    // x(k+1) = 0.8 x(k) + 0.5 u(k-1): linear in the lift z = (x, u[k-1]).
    let sig = signature(1, 1, 0);
    let mut data = Transitions::new(sig.names());
    let mut t = 0usize;
    for episode in 0..5 {
        let mut x = episode as f64 - 2.0;
        let mut u_prev = 0.0;
        for k in 0..30 {
            t += 1;
            let u = ((t * 7919) % 97) as f64 / 48.5 - 1.0;
            let next = 0.8 * x + 0.5 * u_prev;
            // The first sample's "previous input" is not in the data: start the episode after it.
            if k > 0 {
                data.push(vec![x], vec![u], Vec::new(), vec![next], episode)
                    .unwrap();
            }
            x = next;
            u_prev = u;
        }
    }
    let d = Dictionary::from_spec_signals("delay:1:u1", &["x1".into()], &["u1".into()]).unwrap();
    assert_eq!(d.len(), 2);
    assert_eq!(d.names(&["x1".into()]), ["x1", "u1[k-1]"]);
    let pred = koopman::fit_edmd(&sig, &d, &data, 1.0).unwrap();
    // One transition per episode has no past input in the data and is left out.
    assert_eq!(pred.fit.samples, data.len() - 5);
    let a = DMatrix::from_row_slice(2, 2, &[0.8, 0.5, 0.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    assert!((pred.a() - a).amax() < RECOVERY_TOL, "{}", pred.a());
    assert!((pred.b() - b).amax() < RECOVERY_TOL, "{}", pred.b());
    // Lifting needs the past; the file keeps the delays.
    assert!(matches!(
        pred.lift(&[1.0]),
        Err(KoopmanError::Data(koopman::DataError::History {
            need: 1,
            got: 0
        }))
    ));
    let past = koopman::History {
        states: &[vec![0.5]],
        inputs: &[vec![0.25]],
    };
    assert_eq!(
        pred.lift_with_history(&[1.0], past).unwrap().as_slice(),
        [1.0, 0.25]
    );
    let back = koopman::Predictor::from_json(&pred.to_json().unwrap(), "p.json").unwrap();
    assert_eq!(back, pred);
    for bad in [
        "delay:0",
        "delay:21",
        "degree:1+delay:1:nope",
        "delay:1+delay:2",
    ] {
        assert!(
            matches!(
                Dictionary::from_spec_signals(bad, &["x1".into()], &["u1".into()]),
                Err(KoopmanError::DictionarySpec { .. })
            ),
            "{bad}"
        );
    }
}

#[test]
fn a_delay_predictor_of_the_two_zone_building_is_validated_on_episodes() {
    let names: Vec<String> = vec!["t1".into(), "t2".into()];
    let inputs: Vec<String> = vec!["q1".into(), "q2".into()];
    let fit = |spec: &str| {
        let mut opts = FitOptions::new(
            Dictionary::from_spec_signals(spec, &names, &inputs).unwrap(),
            DataSource::Episodes(design(Excitation::Uniform, 600.0)),
        );
        opts.holdout = Some(0.2);
        koopman::fit(&two_zones(), &opts)
    };
    // The plant is linear: a delayed state is a combination of the state, the delayed
    // inputs and the disturbance, and the error says which row.
    assert!(matches!(
        fit("degree:1+delay:2"),
        Err(KoopmanError::RankDeficient { suspect, .. }) if suspect.contains("[k-")
    ));
    let pred = fit("degree:1+delay:2:q1,q2").unwrap();
    assert_eq!(pred.dim(), 2 + 2 * 2);
    // The controller lifts it with the past from its own history (the applied inputs): the
    // closed loop runs and, the delayed inputs carrying nothing, applies what the predictor
    // without delays applies.
    let spec = stlc::check_file(file("specs/two_zones.stl"), &CheckOptions::default()).unwrap();
    let settings = MpcSettings {
        horizon: 4,
        ..MpcSettings::default()
    };
    let weather = stlc::plant::DisturbanceSeries::constant(&[("t_out", 5.0)]);
    let applied = |p: &koopman::Predictor| {
        let mut mpc = Mpc::new(&spec, p, settings.clone()).unwrap();
        let outcome = stlc::experiment::run_closed_loop(
            &mut mpc,
            &two_zones(),
            &[16.0, 17.0],
            &weather,
            6,
            &mut (),
        )
        .unwrap();
        assert_eq!(outcome.trace.steps.len(), 7);
        outcome
            .trace
            .steps
            .iter()
            .take(6)
            .map(|s| s.u.clone())
            .collect::<Vec<_>>()
    };
    let plain = fit("degree:1").unwrap();
    let (with_delays, without) = (applied(&pred), applied(&plain));
    for (a, b) in with_delays.iter().zip(&without) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-4, "{with_delays:?} vs {without:?}");
        }
    }
    let v = pred.fit.validation.as_ref().unwrap();
    // The delayed inputs add nothing but rounding.
    for o in &v.outputs {
        assert!(o.rms.iter().all(|e| *e < 1e-6), "{o:?}");
    }
}

#[test]
fn episodes_must_come_in_order() {
    let sig = signature(1, 1, 0);
    let mut data = Transitions::new(sig.names());
    for (k, e) in [0, 0, 1, 1, 0].into_iter().enumerate() {
        data.push(
            vec![k as f64],
            vec![1.0],
            Vec::new(),
            vec![k as f64 + 1.0],
            e,
        )
        .unwrap();
    }
    assert!(matches!(
        koopman::fit_edmd(&sig, &Dictionary::identity(1), &data, 1.0),
        Err(KoopmanError::Data(koopman::DataError::EpisodeOrder {
            transition: 4,
            previous: 1,
            episode: 0
        }))
    ));
}

/// The single-signal formats name what they cannot describe instead of taking a plant's
/// first input or output: the old transition CSV (one input column) and the operating point
/// by steady output (one output) refuse the two-zone building with its counts.
#[test]
fn single_signal_formats_refuse_a_plant_with_two_inputs_and_outputs() {
    let plant = two_zones();
    let header = koopman::csv_header(&plant).join(",");
    // Where the old format has `u`, the header lists every input.
    assert!(header.contains(",q1,q2,"), "{header}");
    assert!(matches!(
        koopman::read_csv_from(header.as_bytes(), "old.csv", &plant, 0.0),
        Err(KoopmanError::TransitionSignals {
            inputs: 2,
            disturbances: 1,
            ..
        })
    ));
    assert!(matches!(
        koopman::operating_point(&plant, koopman::Nominal::Output(21.0), 0.0, 1.0),
        Err(KoopmanError::OperatingOutputs { outputs: 2 })
    ));
}
