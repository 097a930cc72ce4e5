//! Trajectory synthesis (`stlc solve`, issue 12): the stlpy scenarios of docs/benchmarks.md.
//!
//! - `build/<scenario>_T`: spec + model + x0 → the whole MILP (binding, prediction (sparse:
//!   state columns and dynamics rows), encoding), the part that stlc does before HiGHS; the baseline the solve is compared
//!   with in this process.
//! - `solve/<scenario>_T`: build and solve to proven optimality (HiGHS, one thread, gap 1e-4)
//!   and the monitor's check of the trajectory.
//!
//! Cases: ReachAvoid T = 20 and DoorPuzzle (two key/door pairs) T = 30. The comparison with
//! stlpy + HiGHS and stlpy + Gurobi is `scripts/bench-stlpy.sh` (one script for both sides).
//!
//! `cargo bench --bench solve` (DoorPuzzle T = 30 takes 10-30 s a solve on 2 cores: ten
//! samples are several minutes).

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use stlc::mpc::StepStatus;
use stlc::solve::{self, SolveSettings};
use stlc::{CheckOptions, LinearModel};

struct Case {
    name: &'static str,
    x0: [f64; 4],
    horizon: usize,
}

const CASES: [Case; 2] = [
    Case {
        name: "reach_avoid",
        x0: [1.0, 2.0, 0.0, 0.0],
        horizon: 20,
    },
    Case {
        name: "door_puzzle",
        x0: [6.0, 1.0, 0.0, 0.0],
        horizon: 30,
    },
];

fn bench(c: &mut Criterion) {
    let root = env!("CARGO_MANIFEST_DIR");
    let model = LinearModel::load(format!("{root}/models/double_integrator.toml")).unwrap();
    for case in &CASES {
        let opts = CheckOptions {
            params: vec![("T".to_owned(), case.horizon as f64)],
            ..CheckOptions::default()
        };
        let spec =
            stlc::check_file(format!("{root}/specs/stlpy/{}.stl", case.name), &opts).unwrap();
        let settings = SolveSettings {
            horizon: case.horizon,
            ..SolveSettings::default()
        };
        let id = format!("{}_{}", case.name, case.horizon);
        let first = solve::solve(&spec, model.clone(), &case.x0, &settings).unwrap();
        assert_eq!(first.status, StepStatus::Optimal);
        assert!(first.verified());
        println!(
            "{id}: rho {:?}, {} binaries ({} standard), {} rows",
            first.rho, first.stats.binaries, first.stats.predicate_samples, first.stats.rows
        );
        let mut group = c.benchmark_group("solve");
        group.sample_size(10);
        group.measurement_time(Duration::from_secs(5));
        group.bench_function(format!("build/{id}"), |b| {
            b.iter(|| black_box(solve::compile(&spec, model.clone(), &case.x0, &settings).unwrap()))
        });
        group.bench_function(format!("solve/{id}"), |b| {
            b.iter(|| black_box(solve::solve(&spec, model.clone(), &case.x0, &settings).unwrap()))
        });
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
