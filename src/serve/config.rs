//! The serve config: TOML text → [`ServeConfig`] (the server endpoint, security, timing,
//! fault handling, and every signal of the controller mapped to a node with its unit, scale
//! and declared range), checked against the controller's signals when the loop starts (`bind`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::ServeError;

/// The share of the period kept for writing the inputs and publishing when
/// `timing.write_reserve_s` is not given: the plan's deadline is the rest of the period.
pub const DEFAULT_WRITE_RESERVE_SHARE: f64 = 0.25;

/// Periods without any change after which a measured value is stale, when neither the signal
/// nor `faults.stale_after` says otherwise (the issue's "frozen for three periods").
pub const DEFAULT_STALE_AFTER: u32 = 3;

/// The first wait before reconnecting after a lost connection, seconds (doubled after every
/// failed attempt up to `faults.backoff_max_s`).
pub const DEFAULT_BACKOFF_INITIAL_S: f64 = 0.5;

/// The longest wait between two reconnection attempts, seconds.
pub const DEFAULT_BACKOFF_MAX_S: f64 = 30.0;

/// How long one request (a read, a write, a connection attempt) may take, seconds, when
/// `server.timeout_s` is not given.
pub const DEFAULT_REQUEST_TIMEOUT_S: f64 = 5.0;

/// A serve config, as read from its TOML file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ServeConfig {
    /// The OPC UA server.
    pub server: ServerConfig,
    /// How the session is secured.
    #[serde(default)]
    pub security: SecurityConfig,
    /// The sampling period on the wall clock and the plan's share of it.
    #[serde(default)]
    pub timing: TimingConfig,
    /// What counts as a fault and how the loop recovers.
    #[serde(default)]
    pub faults: FaultConfig,
    /// The measured signals: one table per state of the controller's model, by name.
    #[serde(default)]
    pub measure: BTreeMap<String, SignalNode>,
    /// The disturbances: one table per disturbance of the model, by name. A scalar node is
    /// held over the horizon; an array node is the forecast, one value per sample.
    #[serde(default)]
    pub disturbance: BTreeMap<String, SignalNode>,
    /// The inputs: one table per input of the spec, by name.
    #[serde(default)]
    pub input: BTreeMap<String, InputNode>,
    /// The nodes the loop publishes to.
    #[serde(default)]
    pub publish: PublishConfig,
    /// What a stop (Ctrl-C, SIGTERM) writes before the session is closed.
    #[serde(default)]
    pub stop: StopConfig,
}

/// `[stop]`: the end of a run that is stopped (Ctrl-C, SIGTERM).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StopConfig {
    /// Write every input's `safe` value (and the status `stopped`) after the last cycle
    /// (default true); false leaves the last written inputs on the plant.
    #[serde(default = "yes")]
    pub write_safe: bool,
}

impl Default for StopConfig {
    fn default() -> Self {
        StopConfig { write_safe: true }
    }
}

fn yes() -> bool {
    true
}

/// `[server]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ServerConfig {
    /// The endpoint URL, `opc.tcp://host:port/path`.
    pub endpoint: String,
    /// How long one request may take, seconds.
    #[serde(default = "default_timeout")]
    pub timeout_s: f64,
}

fn default_timeout() -> f64 {
    DEFAULT_REQUEST_TIMEOUT_S
}

/// The message security mode of the session.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
pub enum SecurityMode {
    /// Signed and encrypted (the default).
    #[default]
    SignAndEncrypt,
    /// Signed only.
    Sign,
    /// Neither: accepted only with `--insecure`, with a warning.
    None,
}

/// The security policy of the session.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
pub enum SecurityPolicy {
    /// `Basic256Sha256` (the default).
    #[default]
    Basic256Sha256,
    /// `Aes128_Sha256_RsaOaep`.
    #[serde(rename = "Aes128Sha256RsaOaep")]
    Aes128Sha256RsaOaep,
    /// `Aes256_Sha256_RsaPss`.
    #[serde(rename = "Aes256Sha256RsaPss")]
    Aes256Sha256RsaPss,
    /// No policy (only with mode `None`).
    None,
}

/// `[security]`: the client's certificate and key, the trusted servers, and the user.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SecurityConfig {
    /// The message security mode.
    #[serde(default)]
    pub mode: SecurityMode,
    /// The security policy.
    #[serde(default)]
    pub policy: SecurityPolicy,
    /// The PKI directory: `own/`, `private/`, `trusted/` and `rejected/` certificates.
    /// Relative paths are relative to the config file.
    pub pki_dir: Option<PathBuf>,
    /// The client's certificate (DER), relative to `pki_dir`.
    pub certificate: Option<PathBuf>,
    /// The client's private key (PEM), relative to `pki_dir`.
    pub private_key: Option<PathBuf>,
    /// Trust any server certificate (default false: the server's certificate must be in
    /// `pki_dir/trusted/`).
    #[serde(default)]
    pub trust_server_certs: bool,
    /// The user name; without it the session is anonymous.
    pub user: Option<String>,
    /// A file whose first line is the password.
    pub password_file: Option<PathBuf>,
    /// An environment variable holding the password.
    pub password_env: Option<String>,
}

/// `[timing]`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TimingConfig {
    /// The sampling period on the wall clock, seconds (default: the spec's period). A
    /// smaller value compresses time against a simulated plant.
    pub period_s: Option<f64>,
    /// The part of the period kept for writing and publishing after the plan, seconds
    /// (default: [`DEFAULT_WRITE_RESERVE_SHARE`] of the period).
    pub write_reserve_s: Option<f64>,
}

/// `[faults]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    /// Periods without a change after which a measured value is stale (0: never).
    #[serde(default = "default_stale")]
    pub stale_after: u32,
    /// The first wait before reconnecting, seconds.
    #[serde(default = "default_backoff_initial")]
    pub backoff_initial_s: f64,
    /// The longest wait between reconnection attempts, seconds.
    #[serde(default = "default_backoff_max")]
    pub backoff_max_s: f64,
}

impl Default for FaultConfig {
    fn default() -> Self {
        FaultConfig {
            stale_after: DEFAULT_STALE_AFTER,
            backoff_initial_s: DEFAULT_BACKOFF_INITIAL_S,
            backoff_max_s: DEFAULT_BACKOFF_MAX_S,
        }
    }
}

fn default_stale() -> u32 {
    DEFAULT_STALE_AFTER
}

fn default_backoff_initial() -> f64 {
    DEFAULT_BACKOFF_INITIAL_S
}

fn default_backoff_max() -> f64 {
    DEFAULT_BACKOFF_MAX_S
}

/// A measured signal or disturbance: `value = raw * scale + offset`, in `unit`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SignalNode {
    /// The node id (`ns=2;s=t1`).
    pub node: String,
    /// The unit after scaling; it must be the model's unit of the signal.
    pub unit: Option<String>,
    /// The factor from the node's value to the unit.
    #[serde(default = "one")]
    pub scale: f64,
    /// The offset added after scaling.
    #[serde(default)]
    pub offset: f64,
    /// The declared range `[lo, hi]` of the scaled value: a value outside is a fault.
    pub range: Option<[f64; 2]>,
    /// Periods without a change after which the value is stale (0: never); default
    /// `faults.stale_after` for a measured signal, never for a disturbance.
    pub stale_after: Option<u32>,
}

/// An input: the node receives `value * scale + offset` of the planned value in `unit`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InputNode {
    /// The node id.
    pub node: String,
    /// The planned value's unit; it must be the spec's unit of the input.
    pub unit: Option<String>,
    /// The factor from the unit to the node's value.
    #[serde(default = "one")]
    pub scale: f64,
    /// The offset added after scaling.
    #[serde(default)]
    pub offset: f64,
    /// The safe input, in `unit`: applied at a fault, and when the run is stopped.
    pub safe: f64,
}

fn one() -> f64 {
    1.0
}

/// `[publish]`: the nodes the loop writes its own state to (all optional).
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PublishConfig {
    /// A string node: the step's status (`optimal`, `softened`, ..., or `fault`).
    pub status: Option<String>,
    /// A string node: the fault of the cycle (`stale t1`, ...), empty when there is none.
    pub fault: Option<String>,
    /// A double node: the predicted robustness of the applied plan.
    pub robustness: Option<String>,
    /// Boolean nodes, one per requirement by name: the hosted monitor's last decided verdict.
    #[serde(default)]
    pub verdicts: BTreeMap<String, String>,
}

impl ServeConfig {
    /// Reads and checks the config file at `path` (relative paths in it are made relative to
    /// its directory).
    pub fn load(path: &Path) -> Result<ServeConfig, ServeError> {
        let text = std::fs::read_to_string(path).map_err(|source| ServeError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let mut config = ServeConfig::from_toml(&text, &path.display().to_string())?;
        let dir = path.parent().unwrap_or_else(|| Path::new(""));
        let s = &mut config.security;
        for p in [&mut s.pki_dir, &mut s.password_file].into_iter().flatten() {
            if p.is_relative() {
                *p = dir.join(&*p);
            }
        }
        Ok(config)
    }

    /// Parses and checks config text; `path` names it in errors.
    pub fn from_toml(text: &str, path: &str) -> Result<ServeConfig, ServeError> {
        let config: ServeConfig = toml::from_str(text).map_err(|e| ServeError::Parse {
            path: path.to_owned(),
            message: e.message().to_owned() + &span_note(text, e.span()),
        })?;
        config.validate(path)?;
        Ok(config)
    }

    fn validate(&self, path: &str) -> Result<(), ServeError> {
        let invalid = |key: String, reason: &str| ServeError::Invalid {
            path: path.to_owned(),
            key,
            reason: reason.to_owned(),
        };
        if !self.server.endpoint.starts_with("opc.tcp://") {
            return Err(invalid(
                "server.endpoint".into(),
                "an OPC UA TCP endpoint starts with `opc.tcp://`",
            ));
        }
        positive(self.server.timeout_s)
            .ok_or_else(|| invalid("server.timeout_s".into(), POSITIVE_SECONDS))?;
        if let Some(p) = self.timing.period_s {
            positive(p).ok_or_else(|| invalid("timing.period_s".into(), POSITIVE_SECONDS))?;
        }
        if let Some(r) = self.timing.write_reserve_s {
            if !(r.is_finite() && r >= 0.0) {
                return Err(invalid(
                    "timing.write_reserve_s".into(),
                    "must be a number of seconds, zero or more",
                ));
            }
            if self.timing.period_s.is_some_and(|p| r >= p) {
                return Err(invalid(
                    "timing.write_reserve_s".into(),
                    "must be shorter than `timing.period_s`",
                ));
            }
        }
        let f = &self.faults;
        positive(f.backoff_initial_s)
            .ok_or_else(|| invalid("faults.backoff_initial_s".into(), POSITIVE_SECONDS))?;
        if positive(f.backoff_max_s).is_none_or(|max| max < f.backoff_initial_s) {
            return Err(invalid(
                "faults.backoff_max_s".into(),
                "must be seconds no smaller than `faults.backoff_initial_s`, below 1.8e19 (a `Duration`)",
            ));
        }
        for (table, nodes) in [
            ("measure", &self.measure),
            ("disturbance", &self.disturbance),
        ] {
            for (name, n) in nodes {
                check_node(&n.node).map_err(|r| invalid(format!("{table}.{name}.node"), r))?;
                if !(n.scale.is_finite() && n.scale != 0.0) {
                    return Err(invalid(
                        format!("{table}.{name}.scale"),
                        "must be a finite, nonzero number",
                    ));
                }
                if !n.offset.is_finite() {
                    return Err(invalid(format!("{table}.{name}.offset"), "must be finite"));
                }
                if let Some([lo, hi]) = n.range
                    && !(lo.is_finite() && hi.is_finite() && lo <= hi)
                {
                    return Err(invalid(
                        format!("{table}.{name}.range"),
                        "must be `[lo, hi]` with finite `lo <= hi`",
                    ));
                }
            }
        }
        for (name, n) in &self.input {
            check_node(&n.node).map_err(|r| invalid(format!("input.{name}.node"), r))?;
            if !(n.scale.is_finite() && n.scale != 0.0) {
                return Err(invalid(
                    format!("input.{name}.scale"),
                    "must be a finite, nonzero number",
                ));
            }
            if !n.offset.is_finite() {
                return Err(invalid(format!("input.{name}.offset"), "must be finite"));
            }
            if !n.safe.is_finite() {
                return Err(invalid(format!("input.{name}.safe"), "must be finite"));
            }
        }
        let p = &self.publish;
        for (key, node) in [
            ("publish.status", &p.status),
            ("publish.fault", &p.fault),
            ("publish.robustness", &p.robustness),
        ] {
            if let Some(node) = node {
                check_node(node).map_err(|r| invalid(key.to_owned(), r))?;
            }
        }
        for (name, node) in &p.verdicts {
            check_node(node).map_err(|r| invalid(format!("publish.verdicts.{name}"), r))?;
        }
        let s = &self.security;
        let none_mode = s.mode == SecurityMode::None;
        let none_policy = s.policy == SecurityPolicy::None;
        if none_mode != none_policy {
            return Err(invalid(
                "security.policy".into(),
                "policy `None` goes with mode `None`, and only with it",
            ));
        }
        if s.password_file.is_some() && s.password_env.is_some() {
            return Err(invalid(
                "security.password_file".into(),
                "give the password in a file or an environment variable, not both",
            ));
        }
        if s.user.is_some() && s.password_file.is_none() && s.password_env.is_none() {
            return Err(invalid(
                "security.user".into(),
                "a user needs `password_file` or `password_env`",
            ));
        }
        Ok(())
    }

    /// The wall-clock period: `timing.period_s`, else the spec's.
    pub fn period_s(&self, spec_period_s: f64) -> f64 {
        self.timing.period_s.unwrap_or(spec_period_s)
    }

    /// The time kept for the write after the plan, seconds.
    pub fn write_reserve_s(&self, spec_period_s: f64) -> f64 {
        self.timing
            .write_reserve_s
            .unwrap_or(DEFAULT_WRITE_RESERVE_SHARE * self.period_s(spec_period_s))
    }

    /// Every node id the loop reads or writes, once each, in a stable order.
    pub fn node_ids(&self) -> Vec<String> {
        let mut ids: Vec<String> = self
            .measure
            .values()
            .chain(self.disturbance.values())
            .map(|n| n.node.clone())
            .chain(self.input.values().map(|n| n.node.clone()))
            .chain(
                [
                    &self.publish.status,
                    &self.publish.fault,
                    &self.publish.robustness,
                ]
                .into_iter()
                .flatten()
                .cloned(),
            )
            .chain(self.publish.verdicts.values().cloned())
            .collect();
        ids.sort();
        ids.dedup();
        ids
    }

    /// The password of `security.user`, from its file (first line) or environment variable;
    /// `None` for an anonymous session. The value is never logged or traced.
    pub fn password(&self) -> Result<Option<String>, ServeError> {
        let s = &self.security;
        if s.user.is_none() {
            return Ok(None);
        }
        if let Some(file) = &s.password_file {
            let text = std::fs::read_to_string(file).map_err(|_| ServeError::Secret {
                key: "security.password_file",
                from: format!("the file `{}`", file.display()),
            })?;
            return Ok(Some(text.lines().next().unwrap_or("").to_owned()));
        }
        if let Some(var) = &s.password_env {
            return std::env::var(var)
                .map(Some)
                .map_err(|_| ServeError::Secret {
                    key: "security.password_env",
                    from: format!("the environment variable `{var}`"),
                });
        }
        Ok(None)
    }
}

/// What [`positive`] requires, as its keys' errors say it.
const POSITIVE_SECONDS: &str =
    "must be a positive number of seconds, below 1.8e19 (what a `Duration` holds)";

/// `v` when it is a positive number of seconds that a [`std::time::Duration`] holds (below
/// about 1.8e19), as the loop's timers need.
fn positive(v: f64) -> Option<f64> {
    (v > 0.0 && std::time::Duration::try_from_secs_f64(v).is_ok()).then_some(v)
}

/// A node id's syntax: `ns=<index>;<i|s|g|b>=<identifier>` or `<i|s|g|b>=<identifier>`.
fn check_node(node: &str) -> Result<(), &'static str> {
    let rest = match node.strip_prefix("ns=") {
        Some(r) => {
            let (ns, rest) = r
                .split_once(';')
                .ok_or("a node id with a namespace reads `ns=2;s=name`")?;
            ns.parse::<u16>()
                .map_err(|_| "the namespace index must be an integer from 0 to 65535")?;
            rest
        }
        None => node,
    };
    let (kind, id) = rest
        .split_once('=')
        .ok_or("a node id reads `ns=2;s=name` (or `i=`, `g=`, `b=`)")?;
    if !matches!(kind, "i" | "s" | "g" | "b") || id.is_empty() {
        return Err("a node id reads `ns=2;s=name` (or `i=`, `g=`, `b=`)");
    }
    if kind == "i" && id.parse::<u32>().is_err() {
        return Err("a numeric identifier (`i=`) must be an integer");
    }
    Ok(())
}

/// ` (line N)` for a TOML error's span, empty without one.
fn span_note(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    span.and_then(|s| text.get(..s.start))
        .map(|before| format!(" (line {})", before.lines().count().max(1)))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
        [server]
        endpoint = "opc.tcp://127.0.0.1:4840/"
        [measure.t1]
        node = "ns=2;s=t1"
        range = [-20, 60]
        [input.q1]
        node = "ns=2;s=q1"
        safe = 0
    "#;

    #[test]
    fn a_minimal_config_is_secure_by_default() {
        let c = ServeConfig::from_toml(MINIMAL, "plant.toml").unwrap();
        assert_eq!(c.security.mode, SecurityMode::SignAndEncrypt);
        assert_eq!(c.security.policy, SecurityPolicy::Basic256Sha256);
        assert_eq!(c.faults.stale_after, DEFAULT_STALE_AFTER);
        assert_eq!(c.period_s(600.0), 600.0);
        assert_eq!(c.write_reserve_s(600.0), 150.0);
    }

    #[test]
    fn errors_name_the_file_and_key() {
        let text = MINIMAL.replace("[-20, 60]", "[60, -20]");
        let e = ServeConfig::from_toml(&text, "plant.toml").unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid value of `measure.t1.range` in `plant.toml`: must be `[lo, hi]` with finite `lo <= hi`"
        );
        let text = MINIMAL.replace("ns=2;s=q1", "ns=x;s=q1");
        let e = ServeConfig::from_toml(&text, "plant.toml").unwrap_err();
        assert!(e.to_string().contains("`input.q1.node`"), "{e}");
        let text = MINIMAL.replace("safe = 0", "safe = 0\nsaef = 1");
        let e = ServeConfig::from_toml(&text, "plant.toml").unwrap_err();
        assert!(e.to_string().contains("unknown field `saef`"), "{e}");
        assert!(e.to_string().contains("line"), "{e}");
    }

    /// Times the loop's clock cannot count are errors of their key, not a panic when the
    /// loop starts its timers.
    #[test]
    fn times_beyond_the_clock_are_invalid() {
        for (key, text) in [
            (
                "server.timeout_s",
                MINIMAL.replace("[server]", "[server]\ntimeout_s = 1e300"),
            ),
            (
                "timing.period_s",
                format!("{MINIMAL}\n[timing]\nperiod_s = 1e300\n"),
            ),
            (
                "faults.backoff_initial_s",
                format!("{MINIMAL}\n[faults]\nbackoff_initial_s = 1e300\n"),
            ),
            (
                "faults.backoff_max_s",
                format!("{MINIMAL}\n[faults]\nbackoff_max_s = 1e300\n"),
            ),
        ] {
            let e = ServeConfig::from_toml(&text, "plant.toml").unwrap_err();
            assert!(e.to_string().contains(&format!("`{key}`")), "{key}: {e}");
            assert!(e.to_string().contains("below 1.8e19"), "{key}: {e}");
        }
    }

    #[test]
    fn a_user_needs_a_secret_source_and_mode_none_needs_policy_none() {
        let text = format!("{MINIMAL}\n[security]\nuser = \"op\"\n");
        let e = ServeConfig::from_toml(&text, "p.toml").unwrap_err();
        assert!(e.to_string().contains("`security.user`"), "{e}");
        let text = format!("{MINIMAL}\n[security]\nmode = \"None\"\n");
        let e = ServeConfig::from_toml(&text, "p.toml").unwrap_err();
        assert!(e.to_string().contains("`security.policy`"), "{e}");
    }

    #[test]
    fn the_password_comes_from_the_environment_and_is_not_in_the_error() {
        let text = format!(
            "{MINIMAL}\n[security]\nuser = \"op\"\npassword_env = \"STLC_SERVE_TEST_NO_SUCH_VAR\"\n"
        );
        let c = ServeConfig::from_toml(&text, "p.toml").unwrap();
        let e = c.password().unwrap_err();
        assert!(e.to_string().contains("STLC_SERVE_TEST_NO_SUCH_VAR"), "{e}");
    }
}
