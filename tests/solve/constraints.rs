//! Snapshots of the whole generated problem (LP text: dynamics through the dense prediction,
//! state bounds as columns, the robust encoding, the objective) for two small scenarios.

use stlc::CheckOptions;
use stlc::milp::print;
use stlc::solve::{self, SolveSettings};

use crate::support::{double_integrator, root, scenario};

fn lp(name: &str, x0: &[f64], horizon: usize, params: &[(&str, f64)]) -> String {
    let mut params: Vec<(String, f64)> = params.iter().map(|&(n, v)| (n.to_owned(), v)).collect();
    params.push(("T".to_owned(), horizon as f64));
    let opts = CheckOptions {
        params,
        ..CheckOptions::default()
    };
    let spec = stlc::check_file(root().join(scenario(name)), &opts).unwrap();
    let settings = SolveSettings {
        horizon,
        ..SolveSettings::default()
    };
    let problem = solve::compile(&spec, double_integrator(), x0, &settings).unwrap();
    let title = format!("{} T={horizon}", scenario(name).display());
    print::lp(problem.open_loop().model(), &title)
}

#[test]
fn reach_avoid_t3() {
    insta::assert_snapshot!(lp("reach_avoid", &[1.0, 2.0, 0.0, 0.0], 3, &[]));
}

#[test]
fn either_or_t4_dwell_2() {
    insta::assert_snapshot!(lp("either_or", &[2.0, 2.0, 0.0, 0.0], 4, &[("dwell", 2.0)]));
}
