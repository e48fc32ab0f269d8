//! Where the robot is and who we are. Credentials come from the environment or a file, never from
//! the command line (a command line is visible to every user of the machine).

use std::path::{Path, PathBuf};
use std::time::Duration;

/// Environment variables read by [`Credentials::from_env`].
pub const USERNAME_ENV: &str = "SOCRATES_SPOT_USERNAME";
pub const PASSWORD_ENV: &str = "SOCRATES_SPOT_PASSWORD";

/// Why the Spot settings cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("no Spot credentials: set {USERNAME_ENV} and {PASSWORD_ENV}, or pass --spot-credentials FILE")]
    NoCredentials,
    #[error("reading the Spot credentials file {path}: {source}")]
    CredentialsFile { path: PathBuf, source: std::io::Error },
    #[error("the Spot credentials file {path} has no `{key}=` line")]
    CredentialsField { path: PathBuf, key: &'static str },
    #[error("the Spot credentials file {path} can be read by other users (mode {mode:o}): chmod 600 it")]
    CredentialsMode { path: PathBuf, mode: u32 },
    #[error("reading the robot's CA certificate {path}: {source}")]
    CaCert { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Invalid(String),
}

/// A user on the robot.
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    pub username: String,
    pub password: String,
}

impl std::fmt::Debug for Credentials {
    // The password never reaches a log.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Credentials").field("username", &self.username).field("password", &"***").finish()
    }
}

impl Credentials {
    /// From [`USERNAME_ENV`] and [`PASSWORD_ENV`].
    pub fn from_env() -> Result<Self, ConfigError> {
        match (std::env::var(USERNAME_ENV), std::env::var(PASSWORD_ENV)) {
            (Ok(username), Ok(password)) if !username.is_empty() => Ok(Self { username, password }),
            _ => Err(ConfigError::NoCredentials),
        }
    }

    /// From a file of `username=…` and `password=…` lines (`#` starts a comment) that only its
    /// owner can read.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let io = |source| ConfigError::CredentialsFile { path: path.to_owned(), source };
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(path).map_err(io)?.permissions().mode() & 0o777;
            if mode & 0o077 != 0 {
                return Err(ConfigError::CredentialsMode { path: path.to_owned(), mode });
            }
        }
        let text = std::fs::read_to_string(path).map_err(io)?;
        let field = |key: &'static str| {
            text.lines()
                .filter(|l| !l.trim_start().starts_with('#'))
                .find_map(|l| l.split_once('=').filter(|(k, _)| k.trim() == key).map(|(_, v)| v.trim().to_owned()))
                .ok_or_else(|| ConfigError::CredentialsField { path: path.to_owned(), key })
        };
        Ok(Self { username: field("username")?, password: field("password")? })
    }

    /// The file when one is given, else the environment.
    pub fn load(file: Option<&Path>) -> Result<Self, ConfigError> {
        match file {
            Some(path) => Self::from_file(path),
            None => Self::from_env(),
        }
    }
}

/// How to reach one Spot and how to drive it.
#[derive(Debug, Clone)]
pub struct SpotConfig {
    /// The robot's address (its IP on the robot's network, or a name that resolves to it).
    pub hostname: String,
    /// The API port (443 on a Spot).
    pub port: u16,
    /// The CA that signed the robot's certificate (PEM). The robot presents a certificate for
    /// `<service>.spot.robot`; the address above is only where to connect.
    pub ca_cert_pem: Vec<u8>,
    pub credentials: Credentials,
    /// Our name in leases, E-stop endpoints and request headers.
    pub client_name: String,
    /// Each RPC's deadline: a link that drops shows within this time.
    pub rpc_timeout: Duration,
    /// The E-stop endpoint's timeout: with no check-in for this long the robot cuts motor power.
    pub estop_timeout: Duration,
    /// A new auth token this often (Spot's last 12 h), and at once when the robot refuses one.
    pub token_refresh: Duration,
    /// Velocity commands are sent this often (≥ 10 Hz) with an `end_time` this far ahead in
    /// robot time.
    pub command_hz: f64,
    pub command_horizon: Duration,
    /// Below this translational speed, commands go as SE2 trajectories (a Spot shakes in place
    /// under slow velocity commands).
    pub slow_speed_mps: f64,
    /// Robot state polling rate.
    pub state_hz: f64,
    /// Camera polling rate (0 = no images) and the image sources: colour JPEG, and depth aligned
    /// with it (`None` = no depth).
    pub image_hz: f64,
    pub color_source: String,
    pub depth_source: Option<String>,
    /// Time-sync round trips before commanding (at least 2).
    pub time_sync_rounds: usize,
}

impl SpotConfig {
    /// Defaults for a Spot with an arm: the hand camera, whose depth is aligned with its colour.
    pub fn new(hostname: impl Into<String>, ca_cert_pem: Vec<u8>, credentials: Credentials) -> Self {
        Self {
            hostname: hostname.into(),
            port: 443,
            ca_cert_pem,
            credentials,
            client_name: format!("socrates-{}", std::process::id()),
            rpc_timeout: Duration::from_millis(1500),
            estop_timeout: Duration::from_secs(5),
            token_refresh: Duration::from_secs(30 * 60),
            command_hz: 20.0,
            command_horizon: Duration::from_millis(500),
            slow_speed_mps: 0.3,
            state_hz: 20.0,
            image_hz: 5.0,
            color_source: "hand_color_image".into(),
            depth_source: Some("hand_depth_in_hand_color_frame".into()),
            time_sync_rounds: 5,
        }
    }

    /// Reads the CA certificate from `path`.
    pub fn read_ca(path: &Path) -> Result<Vec<u8>, ConfigError> {
        std::fs::read(path).map_err(|source| ConfigError::CaCert { path: path.to_owned(), source })
    }

    /// Refuses settings that cannot drive a robot safely.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: String| Err(ConfigError::Invalid(m));
        if self.hostname.trim().is_empty() {
            return bad("the Spot hostname is empty".into());
        }
        if !(self.command_hz.is_finite() && self.command_hz >= 10.0) {
            return bad(format!(
                "command rate {} Hz: a Spot needs velocity commands at 10 Hz or more",
                self.command_hz
            ));
        }
        if self.command_horizon <= Duration::from_secs_f64(1.0 / self.command_hz) {
            return bad("the command horizon must outlast the command period".into());
        }
        if self.time_sync_rounds < 2 {
            return bad("time sync needs at least 2 round trips".into());
        }
        if self.estop_timeout < Duration::from_millis(300) {
            return bad("an E-stop timeout under 0.3 s cannot be kept alive".into());
        }
        if !(self.slow_speed_mps.is_finite() && self.slow_speed_mps >= 0.0) {
            return bad("the slow-speed threshold must be a speed".into());
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn credentials_file_is_read_and_must_be_private() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("spot.cred");
        std::fs::write(&path, "# robot user\nusername = operator\npassword=s3cret=x\n").unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
            assert!(matches!(Credentials::from_file(&path), Err(ConfigError::CredentialsMode { mode: 0o644, .. })));
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        }
        let c = Credentials::from_file(&path).unwrap();
        assert_eq!(c.username, "operator");
        assert_eq!(c.password, "s3cret=x");
        assert!(!format!("{c:?}").contains("s3cret"), "the password must not be printed");
        std::fs::write(&path, "username=a\n").unwrap();
        assert!(matches!(Credentials::from_file(&path), Err(ConfigError::CredentialsField { key: "password", .. })));
    }

    #[test]
    fn settings_that_cannot_drive_safely_are_refused() {
        let creds = Credentials { username: "u".into(), password: "p".into() };
        let ok = SpotConfig::new("192.168.80.3", Vec::new(), creds);
        ok.validate().unwrap();
        let mut slow = ok.clone();
        slow.command_hz = 5.0;
        assert!(slow.validate().unwrap_err().to_string().contains("10 Hz"));
        let mut sync = ok.clone();
        sync.time_sync_rounds = 1;
        assert!(sync.validate().is_err());
        let mut host = ok;
        host.hostname = " ".into();
        assert!(host.validate().is_err());
    }
}
