//! A checked config × a controller → [`Bound`]: every state, disturbance and input of the
//! controller in the controller's order, each with its node, unit conversion, range and stale
//! rule; the publish nodes; and the controller's settings for the loop's period.

use super::ServeError;
use super::config::{SecurityMode, ServeConfig};
use crate::model::Quantity;
use crate::mpc::{Deadline, Mpc, MpcSettings};

/// A measured signal or disturbance, in the controller's order.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SignalSlot {
    /// The controller's name.
    pub name: String,
    /// The node id.
    pub node: String,
    /// `value = raw * scale + offset`.
    pub scale: f64,
    /// See `scale`.
    pub offset: f64,
    /// The declared range of the scaled value.
    pub range: Option<[f64; 2]>,
    /// Periods unchanged after which the value is stale (0: never).
    pub stale_after: u32,
}

/// An input, in the spec's order.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct InputSlot {
    /// The spec's name.
    pub name: String,
    /// The node id.
    pub node: String,
    /// `written = value * scale + offset`.
    pub scale: f64,
    /// See `scale`.
    pub offset: f64,
    /// The safe input, in the spec's unit.
    pub safe: f64,
}

/// The config bound to one controller.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Bound {
    /// The measured states, in the model's order (`Measurement::state`).
    pub states: Vec<SignalSlot>,
    /// The disturbances, in the controller's order (`Measurement::forecast`).
    pub disturbances: Vec<SignalSlot>,
    /// The inputs, in the spec's order (`Decision::inputs`).
    pub inputs: Vec<InputSlot>,
    /// The status node.
    pub status: Option<String>,
    /// The fault node.
    pub fault: Option<String>,
    /// The robustness node.
    pub robustness: Option<String>,
    /// Per monitored requirement (`Mpc::monitored_requirements` order), its verdict node.
    pub verdicts: Vec<Option<String>>,
    /// Whether a stop writes the safe input (`[stop] write_safe`).
    pub safe_on_stop: bool,
}

/// The controller's settings for a loop over `config`: a plan deadline of the wall period
/// less the write reserve (or the settings' own, if shorter), the same budget for the
/// overrun warning, and the hosted monitor when verdicts are published.
pub fn loop_settings(
    config: &ServeConfig,
    spec_period_s: f64,
    settings: MpcSettings,
) -> MpcSettings {
    let period = config.period_s(spec_period_s);
    let budget = (period - config.write_reserve_s(spec_period_s)).max(0.0);
    let deadline = match settings.deadline {
        Some(Deadline::Seconds(d)) => Some(Deadline::Seconds(d.min(budget))),
        Some(Deadline::Relaxations(n)) => Some(Deadline::Relaxations(n)),
        None => Some(Deadline::Seconds(budget)),
    };
    MpcSettings {
        deadline,
        step_time_budget_s: Some(budget),
        monitor: settings.monitor || !config.publish.verdicts.is_empty(),
        ..settings
    }
}

/// Checks that the config maps every signal of `mpc` and nothing else, in the right units,
/// and that security mode `None` comes with `insecure`.
pub(crate) fn bind(
    config: &ServeConfig,
    mpc: &Mpc,
    path: &str,
    insecure: bool,
) -> Result<Bound, ServeError> {
    if config.security.mode == SecurityMode::None && !insecure {
        return Err(ServeError::Insecure {
            path: path.to_owned(),
        });
    }
    let model = mpc.model();
    let states = model.measured_states();
    let linear = model.linear().signals();
    // Each name with its unit in the model (none when the model does not declare it).
    let with_units = |names: Vec<String>, quantities: &[Quantity]| -> Vec<(String, String)> {
        names
            .into_iter()
            .map(|n| {
                let unit = quantities
                    .iter()
                    .find(|q| q.name == n)
                    .map(|q| q.unit.clone())
                    .unwrap_or_default();
                (n, unit)
            })
            .collect()
    };
    let dist_units = with_units(mpc.disturbance_names(), &linear.disturbances);
    let input_units = with_units(mpc.input_names(), &linear.inputs);
    let state_units: Vec<(String, String)> = states
        .iter()
        .map(|q| (q.name.clone(), q.unit.clone()))
        .collect();

    let signals = |table: &'static str,
                   role: &'static str,
                   nodes: &std::collections::BTreeMap<String, super::config::SignalNode>,
                   wanted: &[(String, String)],
                   default_stale: u32|
     -> Result<Vec<SignalSlot>, ServeError> {
        unknown(path, table, role, nodes.keys(), wanted)?;
        wanted
            .iter()
            .map(|(name, unit)| {
                let n = nodes.get(name).ok_or_else(|| ServeError::Unmapped {
                    path: path.to_owned(),
                    role,
                    table,
                    name: name.clone(),
                })?;
                check_unit(path, table, name, n.unit.as_deref(), unit)?;
                Ok(SignalSlot {
                    name: name.clone(),
                    node: n.node.clone(),
                    scale: n.scale,
                    offset: n.offset,
                    range: n.range,
                    stale_after: n.stale_after.unwrap_or(default_stale),
                })
            })
            .collect()
    };
    let states = signals(
        "measure",
        "state",
        &config.measure,
        &state_units,
        config.faults.stale_after,
    )?;
    let disturbances = signals(
        "disturbance",
        "disturbance",
        &config.disturbance,
        &dist_units,
        0,
    )?;
    unknown(path, "input", "input", config.input.keys(), &input_units)?;
    let inputs = input_units
        .iter()
        .map(|(name, unit)| {
            let n = config.input.get(name).ok_or_else(|| ServeError::Unmapped {
                path: path.to_owned(),
                role: "input",
                table: "input",
                name: name.clone(),
            })?;
            check_unit(path, "input", name, n.unit.as_deref(), unit)?;
            Ok(InputSlot {
                name: name.clone(),
                node: n.node.clone(),
                scale: n.scale,
                offset: n.offset,
                safe: n.safe,
            })
        })
        .collect::<Result<Vec<_>, ServeError>>()?;
    let monitored = mpc.monitored_requirements();
    let requirements: Vec<(String, String)> = mpc
        .spec()
        .requirements
        .iter()
        .map(|r| (r.name.clone(), String::new()))
        .collect();
    unknown(
        path,
        "publish.verdicts",
        "requirement",
        config.publish.verdicts.keys(),
        &requirements,
    )?;
    let verdicts = monitored
        .iter()
        .map(|r| config.publish.verdicts.get(r).cloned())
        .collect();
    Ok(Bound {
        states,
        disturbances,
        inputs,
        status: config.publish.status.clone(),
        fault: config.publish.fault.clone(),
        robustness: config.publish.robustness.clone(),
        verdicts,
        safe_on_stop: config.stop.write_safe,
    })
}

/// A config name that is not one of `wanted`.
fn unknown<'a>(
    path: &str,
    table: &'static str,
    role: &'static str,
    names: impl Iterator<Item = &'a String>,
    wanted: &[(String, String)],
) -> Result<(), ServeError> {
    for name in names {
        if !wanted.iter().any(|(w, _)| w == name) {
            let list: Vec<String> = wanted.iter().map(|(w, _)| format!("`{w}`")).collect();
            return Err(ServeError::UnknownSignal {
                path: path.to_owned(),
                table,
                role,
                name: name.clone(),
                help: if list.is_empty() {
                    format!("the controller has no {role}")
                } else {
                    format!("the controller's: {}", list.join(", "))
                },
            });
        }
    }
    Ok(())
}

/// The config's unit (if given) must be the controller's.
fn check_unit(
    path: &str,
    table: &str,
    name: &str,
    given: Option<&str>,
    model: &str,
) -> Result<(), ServeError> {
    match given {
        Some(u) if !crate::units::same_unit(Some(u), model) => Err(ServeError::Invalid {
            path: path.to_owned(),
            key: format!("{table}.{name}.unit"),
            reason: format!(
                "the controller's unit is `{model}`: convert with `scale` and `offset`, and give `unit = \"{model}\"`"
            ),
        }),
        _ => Ok(()),
    }
}
