//! Arguments every service binary shares (after zenoh's `examples/src/lib.rs` `CommonArgs`).

use std::path::PathBuf;

use crate::RuntimeError;

/// Zenoh node mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    Peer,
    Client,
    Router,
}

impl Mode {
    fn as_str(self) -> &'static str {
        match self {
            Self::Peer => "peer",
            Self::Client => "client",
            Self::Router => "router",
        }
    }
}

/// A password: kept out of `Debug` output and logs.
#[derive(Clone, Default, PartialEq, Eq)]
pub struct Secret(pub String);

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("<redacted>")
    }
}

/// How to reach the Zenoh network, which robot to serve, and where to send traces.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct CommonArgs {
    /// A Zenoh configuration file (JSON5), e.g. one of `deploy/zenoh/*.json5`.
    #[arg(short, long, env = "SOCRATES_ZENOH_CONFIG")]
    pub config: Option<PathBuf>,
    /// Zenoh mode.
    #[arg(short, long, value_enum, env = "SOCRATES_ZENOH_MODE")]
    pub mode: Option<Mode>,
    /// Endpoints to connect to, e.g. `tcp/192.168.1.10:7447` (repeat, or comma-separate in the
    /// environment variable).
    #[arg(short = 'e', long, env = "SOCRATES_CONNECT", value_delimiter = ',')]
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. `tcp/0.0.0.0:7447`.
    #[arg(short, long, env = "SOCRATES_LISTEN", value_delimiter = ',')]
    pub listen: Vec<String>,
    /// Turn Zenoh multicast scouting on. Off by default: it does not cross Docker bridges or
    /// routed networks, and a stray session should not join a live robot's network by accident.
    #[arg(long)]
    pub multicast_scouting: bool,
    /// Any other Zenoh setting as `KEY:VALUE` with a JSON5 value, e.g.
    /// `--cfg 'transport/link/tx/lease:3000'` (repeatable; applied last).
    #[arg(long = "cfg", value_name = "KEY:VALUE")]
    pub cfg: Vec<String>,
    /// User name for Zenoh authentication (a role of `deploy/make-secrets.sh`: robot,
    /// perception, search, approach, console, cli). The password comes from
    /// `SOCRATES_ZENOH_PASSWORD` or `--zenoh-password-file`, never the command line.
    #[arg(long, env = "SOCRATES_ZENOH_USER")]
    pub zenoh_user: Option<String>,
    /// A file holding the Zenoh password (first line).
    #[arg(long, env = "SOCRATES_ZENOH_PASSWORD_FILE")]
    pub zenoh_password_file: Option<PathBuf>,
    /// The Zenoh password (environment only, so it never shows in a process list).
    #[arg(skip = std::env::var("SOCRATES_ZENOH_PASSWORD").ok().map(Secret))]
    pub zenoh_password: Option<Secret>,
    /// CA certificate that signed the router's TLS certificate (for `tls/` endpoints).
    #[arg(long, env = "SOCRATES_ZENOH_TLS_CA")]
    pub tls_ca: Option<PathBuf>,
    /// Name of the robot whose keys to use (`socrates/<robot>/...`).
    #[arg(long, env = "SOCRATES_ROBOT", default_value = "sim")]
    pub robot: String,
    /// Export traces over OTLP/HTTP to this collector, e.g. `http://127.0.0.1:4318`.
    #[arg(long, env = "OTEL_EXPORTER_OTLP_ENDPOINT")]
    pub otlp_endpoint: Option<String>,
}

impl CommonArgs {
    /// The Zenoh configuration these arguments describe.
    pub fn zenoh_config(&self) -> Result<zenoh::Config, RuntimeError> {
        let mut config = match &self.config {
            Some(path) => {
                zenoh::Config::from_file(path).map_err(|e| RuntimeError::Config(format!("{}: {e}", path.display())))?
            }
            None => zenoh::Config::default(),
        };
        let mut set = |key: &str, value: String| {
            config.insert_json5(key, &value).map_err(|e| RuntimeError::Config(format!("{key} = {value}: {e}")))
        };
        if let Some(mode) = self.mode {
            set("mode", format!("{:?}", mode.as_str()))?;
        }
        if !self.connect.is_empty() {
            set("connect/endpoints", json_list(&self.connect))?;
        }
        if !self.listen.is_empty() {
            set("listen/endpoints", json_list(&self.listen))?;
        }
        if self.multicast_scouting {
            set("scouting/multicast/enabled", "true".into())?;
        } else if self.config.is_none() {
            set("scouting/multicast/enabled", "false".into())?;
        }
        if let Some(user) = &self.zenoh_user {
            let password = match (&self.zenoh_password_file, &self.zenoh_password) {
                (Some(f), _) => std::fs::read_to_string(f)
                    .map_err(|e| RuntimeError::Config(format!("{}: {e}", f.display())))?
                    .lines()
                    .next()
                    .unwrap_or_default()
                    .to_owned(),
                (None, Some(p)) => p.0.clone(),
                (None, None) => {
                    return Err(RuntimeError::Config(format!(
                        "Zenoh user {user:?} has no password: set SOCRATES_ZENOH_PASSWORD or --zenoh-password-file"
                    )))
                }
            };
            set("transport/auth/usrpwd/user", json_string(user))?;
            set("transport/auth/usrpwd/password", json_string(&password))?;
        }
        if let Some(ca) = &self.tls_ca {
            set("transport/link/tls/root_ca_certificate", json_string(&ca.display().to_string()))?;
        }
        for kv in &self.cfg {
            let (key, value) =
                kv.split_once(':').ok_or_else(|| RuntimeError::Config(format!("--cfg {kv:?} is not KEY:VALUE")))?;
            set(key, value.to_owned())?;
        }
        Ok(config)
    }

    /// Opens a Zenoh session with this configuration.
    pub async fn open_session(&self) -> Result<zenoh::Session, RuntimeError> {
        let config = self.zenoh_config()?;
        zenoh::open(config).await.map_err(|e| RuntimeError::Zenoh(format!("opening the session: {e}")))
    }
}

fn json_string(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).unwrap_or_else(|_| "[]".into())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn builds_config_and_rejects_bad_cfg() {
        let args = CommonArgs {
            mode: Some(Mode::Client),
            connect: vec!["tcp/127.0.0.1:7447".into()],
            cfg: vec!["transport/link/tx/lease:3000".into()],
            robot: "sim".into(),
            ..Default::default()
        };
        let config = args.zenoh_config().unwrap();
        assert_eq!(config.get_json("mode").unwrap(), "\"client\"");
        assert_eq!(config.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(config.get_json("transport/link/tx/lease").unwrap(), "3000");

        let bad = CommonArgs { cfg: vec!["no-colon".into()], ..Default::default() };
        assert!(matches!(bad.zenoh_config(), Err(RuntimeError::Config(_))));
        let unknown = CommonArgs { cfg: vec!["not/a/key:1".into()], ..Default::default() };
        assert!(matches!(unknown.zenoh_config(), Err(RuntimeError::Config(_))));
        let missing = CommonArgs { config: Some("/nonexistent.json5".into()), ..Default::default() };
        assert!(matches!(missing.zenoh_config(), Err(RuntimeError::Config(_))));
    }

    #[test]
    fn shipped_deploy_configs_load_with_multicast_off() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/zenoh");
        for (file, mode) in [("router.json5", "\"router\""), ("client.json5", "\"client\"")] {
            let args = CommonArgs { config: Some(dir.join(file)), ..Default::default() };
            let config = args.zenoh_config().unwrap();
            assert_eq!(config.get_json("mode").unwrap(), mode, "{file}");
            assert_eq!(config.get_json("scouting/multicast/enabled").unwrap(), "false", "{file}");
        }
    }
}
