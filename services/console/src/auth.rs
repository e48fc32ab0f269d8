//! Access control: one operator password (stored only as an Argon2id hash), server-side
//! sessions in an `HttpOnly; SameSite=Strict` cookie, a per-session CSRF token that every
//! state-changing request must echo in a header, an `Origin` check, and a back-off on failed
//! logins per client address (with a ceiling over all addresses and a bound on verifications
//! running at once).

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use argon2::password_hash::{PasswordHash, PasswordHasher, PasswordVerifier, SaltString};
use argon2::Argon2;
use axum::http::{header, HeaderMap};
use rand::RngCore;

/// Name of the session cookie.
pub const SESSION_COOKIE: &str = "socrates_session";
/// Header that carries the CSRF token on every state-changing request.
pub const CSRF_HEADER: &str = "x-csrf-token";

/// Consecutive failed logins from one client address after which that address is refused for
/// [`LOCKOUT`]. Others still log in: one noisy client does not lock the operator out.
pub const MAX_FAILURES: u32 = 5;
/// How long logins are refused after [`MAX_FAILURES`] failures.
pub const LOCKOUT: Duration = Duration::from_secs(30);
/// Failed logins from all addresses together, within one [`GLOBAL_WINDOW`], after which every
/// address is refused for [`LOCKOUT`] (many addresses guessing at once).
pub const GLOBAL_MAX_FAILURES: u32 = 50;
pub const GLOBAL_WINDOW: Duration = Duration::from_secs(60);
/// Password verifications running at once. Each holds Argon2's 19 MiB; a request beyond this is
/// answered at once ("busy") instead of queueing memory and CPU.
pub const MAX_VERIFYING: usize = 2;
/// Client addresses whose failures are remembered; beyond this the global ceiling applies to
/// newcomers (the table cannot be grown without bound by forged sources).
const MAX_TRACKED: usize = 4096;

/// Why a password or hash was not accepted.
#[derive(Debug, thiserror::Error)]
pub enum AuthError {
    #[error("the password hash is not an Argon2 PHC string ($argon2id$...): {0}")]
    BadHash(String),
    #[error("the password is empty")]
    EmptyPassword,
}

/// Hashes `password` as an Argon2id PHC string (what `socrates console hash-password` prints
/// and what the console's configuration holds).
pub fn hash_password(password: &str) -> Result<String, AuthError> {
    if password.is_empty() {
        return Err(AuthError::EmptyPassword);
    }
    let mut salt = [0u8; 16];
    rand::rng().fill_bytes(&mut salt);
    let salt = SaltString::encode_b64(&salt).map_err(|e| AuthError::BadHash(e.to_string()))?;
    Argon2::default()
        .hash_password(password.as_bytes(), &salt)
        .map(|h| h.to_string())
        .map_err(|e| AuthError::BadHash(e.to_string()))
}

/// A random token: 32 bytes, hex.
pub fn random_token() -> String {
    let mut b = [0u8; 32];
    rand::rng().fill_bytes(&mut b);
    hex::encode(b)
}

/// A password a person can type: 16 characters from an alphabet without look-alikes.
pub fn random_password() -> String {
    const ALPHABET: &[u8] = b"abcdefghjkmnpqrstuvwxyz23456789";
    let mut b = [0u8; 16];
    rand::rng().fill_bytes(&mut b);
    b.iter().map(|x| ALPHABET[usize::from(*x) % ALPHABET.len()] as char).collect()
}

/// One logged-in browser.
#[derive(Debug, Clone)]
pub struct SessionInfo {
    /// The session's id (the cookie's value).
    pub id: String,
    /// Echoed in [`CSRF_HEADER`] by every state-changing request.
    pub csrf: String,
    /// The operator's name as they gave it at login (shown as who answered).
    pub user: String,
    expires: Instant,
}

/// Why a login failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LoginError {
    WrongPassword,
    /// Too many failures (from this address, or from all together): try again after this long.
    LockedOut(Duration),
    /// [`MAX_VERIFYING`] verifications are running: try again in a moment.
    Busy,
}

/// One address's record.
#[derive(Debug, Default)]
struct Failures {
    /// Failed and in-flight attempts since the last success or lockout.
    count: u32,
    locked_until: Option<Instant>,
    last: Option<Instant>,
}

/// What the login limiter knows, under one lock.
#[derive(Debug, Default)]
struct Limiter {
    by_client: HashMap<IpAddr, Failures>,
    /// Failures from every address in the current global window, and when it started.
    global: (u32, Option<Instant>),
    global_locked_until: Option<Instant>,
    verifying: usize,
}

impl Limiter {
    /// Counts an attempt from `client` before its password is verified (so parallel guesses
    /// are counted while they run), or says why it is refused.
    fn admit(&mut self, client: IpAddr, now: Instant, lockout: Duration) -> Result<(), LoginError> {
        if let Some(until) = self.global_locked_until.filter(|u| *u > now) {
            return Err(LoginError::LockedOut(until - now));
        }
        if let Some(until) = self.by_client.get(&client).and_then(|f| f.locked_until).filter(|u| *u > now) {
            return Err(LoginError::LockedOut(until - now));
        }
        if self.verifying >= MAX_VERIFYING {
            return Err(LoginError::Busy);
        }
        if !self.by_client.contains_key(&client) && self.by_client.len() >= MAX_TRACKED {
            self.by_client
                .retain(|_, f| f.locked_until.is_some_and(|u| u > now) || f.last.is_some_and(|t| now - t < lockout));
            if self.by_client.len() >= MAX_TRACKED {
                return Err(LoginError::LockedOut(lockout));
            }
        }
        let f = self.by_client.entry(client).or_default();
        if f.locked_until.is_some_and(|u| u <= now) {
            f.locked_until = None;
        }
        if f.count >= MAX_FAILURES {
            // The earlier attempts are still being verified: this one would be one too many.
            return Err(LoginError::LockedOut(lockout));
        }
        f.count += 1;
        f.last = Some(now);
        self.verifying += 1;
        Ok(())
    }

    /// The verification of an admitted attempt ended.
    fn finish(&mut self, client: IpAddr, ok: bool, now: Instant, lockout: Duration, window: Duration) {
        self.verifying = self.verifying.saturating_sub(1);
        let f = self.by_client.entry(client).or_default();
        if ok {
            f.count = 0;
            return;
        }
        if f.count >= MAX_FAILURES {
            f.count = 0;
            f.locked_until = Some(now + lockout);
        }
        let (failures, since) = &mut self.global;
        if since.is_none_or(|t| now - t >= window) {
            *failures = 0;
            *since = Some(now);
        }
        *failures += 1;
        if *failures >= GLOBAL_MAX_FAILURES {
            *failures = 0;
            *since = None;
            self.global_locked_until = Some(now + lockout);
        }
    }
}

/// Password check and session store.
#[derive(Debug)]
pub struct Auth {
    hash: String,
    ttl: Duration,
    /// [`LOCKOUT`] (shorter in the tests, so its end can be waited for).
    lockout: Duration,
    /// [`GLOBAL_WINDOW`].
    global_window: Duration,
    sessions: Mutex<HashMap<String, SessionInfo>>,
    limiter: Mutex<Limiter>,
}

impl Auth {
    /// `password_hash`: an Argon2 PHC string; sessions live `ttl` after their last use.
    pub fn new(password_hash: &str, ttl: Duration) -> Result<Self, AuthError> {
        PasswordHash::new(password_hash).map_err(|e| AuthError::BadHash(e.to_string()))?;
        Ok(Self {
            hash: password_hash.to_owned(),
            ttl,
            lockout: LOCKOUT,
            global_window: GLOBAL_WINDOW,
            sessions: Mutex::new(HashMap::new()),
            limiter: Mutex::new(Limiter::default()),
        })
    }

    /// Checks the password of a login from `client` (slow on purpose: call off the async
    /// workers) and opens a session. The attempt counts against `client` before the check runs.
    pub fn login(&self, client: IpAddr, password: &str, user: &str) -> Result<SessionInfo, LoginError> {
        let limiter = || self.limiter.lock().unwrap_or_else(|p| p.into_inner());
        limiter().admit(client, Instant::now(), self.lockout)?;
        let ok = PasswordHash::new(&self.hash)
            .map(|h| Argon2::default().verify_password(password.as_bytes(), &h).is_ok())
            .unwrap_or(false);
        let now = Instant::now();
        limiter().finish(client, ok, now, self.lockout, self.global_window);
        if !ok {
            return Err(LoginError::WrongPassword);
        }
        let user = user.trim();
        let user: String = if user.is_empty() { "operator".into() } else { user.chars().take(40).collect() };
        let info = SessionInfo { id: random_token(), csrf: random_token(), user, expires: now + self.ttl };
        let mut sessions = self.sessions.lock().unwrap_or_else(|p| p.into_inner());
        sessions.retain(|_, s| s.expires > now);
        sessions.insert(info.id.clone(), info.clone());
        Ok(info)
    }

    /// The live session named by the request's cookie; extends it.
    pub fn session(&self, headers: &HeaderMap) -> Option<SessionInfo> {
        let id = cookie(headers, SESSION_COOKIE)?;
        let now = Instant::now();
        let mut sessions = self.sessions.lock().unwrap_or_else(|p| p.into_inner());
        match sessions.get_mut(&id) {
            Some(s) if s.expires > now => {
                s.expires = now + self.ttl;
                Some(s.clone())
            }
            Some(_) => {
                sessions.remove(&id);
                None
            }
            None => None,
        }
    }

    /// Whether session `id` is still open (for long-lived event streams).
    pub fn is_open(&self, id: &str) -> bool {
        let sessions = self.sessions.lock().unwrap_or_else(|p| p.into_inner());
        sessions.get(id).is_some_and(|s| s.expires > Instant::now())
    }

    pub fn logout(&self, id: &str) {
        self.sessions.lock().unwrap_or_else(|p| p.into_inner()).remove(id);
    }

    /// The `Set-Cookie` value that opens `session` (`secure`: add `Secure`, behind HTTPS).
    pub fn cookie_for(&self, session: &SessionInfo, secure: bool) -> String {
        format!(
            "{SESSION_COOKIE}={}; Path=/; HttpOnly; SameSite=Strict; Max-Age={}{}",
            session.id,
            self.ttl.as_secs(),
            if secure { "; Secure" } else { "" }
        )
    }
}

/// The `Set-Cookie` value that clears the session cookie.
pub fn clearing_cookie() -> String {
    format!("{SESSION_COOKIE}=; Path=/; HttpOnly; SameSite=Strict; Max-Age=0")
}

/// The value of cookie `name` in the request.
pub fn cookie(headers: &HeaderMap, name: &str) -> Option<String> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|kv| kv.trim().split_once('='))
        .find(|(k, _)| *k == name)
        .map(|(_, v)| v.to_owned())
}

/// Whether a request's `Host` names this console: an IP address (with its port or not), which a
/// rebinding attack cannot use, `localhost`, or one of `public_hosts` (compared without case,
/// with or without the port). A missing Host (HTTP/1.0) is refused too.
pub fn host_allowed(headers: &HeaderMap, public_hosts: &[String]) -> bool {
    let Some(host) = headers.get(header::HOST).and_then(|h| h.to_str().ok()) else { return false };
    let host = host.trim().to_ascii_lowercase();
    // `[v6]:port`, `[v6]`, `name:port`, `v4:port`, `name`.
    let name = if let Some(rest) = host.strip_prefix('[') {
        match rest.split_once(']') {
            Some((v6, port)) if port.is_empty() || port.strip_prefix(':').is_some_and(|p| p.parse::<u16>().is_ok()) => {
                return v6.parse::<std::net::Ipv6Addr>().is_ok();
            }
            _ => return false,
        }
    } else {
        match host.rsplit_once(':') {
            Some((name, port)) if port.parse::<u16>().is_ok() => name.to_owned(),
            Some(_) => return false,
            None => host.clone(),
        }
    };
    if name.parse::<std::net::Ipv4Addr>().is_ok() || name == "localhost" {
        return true;
    }
    public_hosts.iter().map(|h| h.trim().to_ascii_lowercase()).any(|h| h == host || h == name)
}

/// Why a request was taken for a cross-site one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CrossSite {
    #[error("the Origin {0:?} is not this console's")]
    ForeignOrigin(String),
    #[error("the browser marked the request cross-site")]
    FetchSite,
    #[error("missing or wrong {CSRF_HEADER} header")]
    Token,
}

/// Rejects requests a foreign page could have made: an `Origin` other than this host, a
/// `Sec-Fetch-Site: cross-site`, and (with a session) a missing or wrong CSRF token.
pub fn check_same_origin(headers: &HeaderMap, csrf: Option<&str>) -> Result<(), CrossSite> {
    let host = headers.get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or_default();
    if let Some(origin) = headers.get(header::ORIGIN).and_then(|o| o.to_str().ok()) {
        let ok = origin.strip_prefix("http://").or_else(|| origin.strip_prefix("https://")) == Some(host);
        if !ok || host.is_empty() {
            return Err(CrossSite::ForeignOrigin(origin.to_owned()));
        }
    }
    if headers.get("sec-fetch-site").and_then(|v| v.to_str().ok()) == Some("cross-site") {
        return Err(CrossSite::FetchSite);
    }
    if let Some(want) = csrf {
        let got = headers.get(CSRF_HEADER).and_then(|v| v.to_str().ok()).unwrap_or_default();
        if !constant_time_eq(got.as_bytes(), want.as_bytes()) {
            return Err(CrossSite::Token);
        }
    }
    Ok(())
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    const HERE: IpAddr = IpAddr::V4(std::net::Ipv4Addr::LOCALHOST);
    const THERE: IpAddr = IpAddr::V4(std::net::Ipv4Addr::new(10, 0, 0, 7));

    #[test]
    fn the_hash_verifies_only_its_password_and_failures_lock_out() {
        let hash = hash_password("correct horse").unwrap();
        assert!(hash.starts_with("$argon2id$"), "{hash}");
        assert!(!hash.contains("correct horse"));
        assert!(Auth::new("plain text", Duration::from_secs(60)).is_err());
        let auth = Auth::new(&hash, Duration::from_secs(60)).unwrap();
        let s = auth.login(HERE, "correct horse", " ada ").unwrap();
        assert_eq!(s.user, "ada");
        let mut h = HeaderMap::new();
        h.insert(header::COOKIE, HeaderValue::from_str(&format!("a=b; {SESSION_COOKIE}={}", s.id)).unwrap());
        assert_eq!(auth.session(&h).unwrap().csrf, s.csrf);
        auth.logout(&s.id);
        assert!(auth.session(&h).is_none());
        for _ in 0..MAX_FAILURES {
            assert_eq!(auth.login(HERE, "wrong", "x").unwrap_err(), LoginError::WrongPassword);
        }
        // Locked out: even the right password waits, from that address.
        assert!(matches!(auth.login(HERE, "correct horse", "x"), Err(LoginError::LockedOut(_))));
        // Another address is not locked out by it.
        assert!(auth.login(THERE, "correct horse", "x").is_ok());
    }

    /// Parallel guesses from one address are counted while they are verified: of 60 at once, at
    /// most MAX_FAILURES are verified at all, never more than MAX_VERIFYING at a time; the rest
    /// are refused at once (locked out, or busy).
    #[test]
    fn parallel_guesses_are_counted_before_they_are_verified() {
        let hash = hash_password("correct horse").unwrap();
        let auth = std::sync::Arc::new(Auth::new(&hash, Duration::from_secs(60)).unwrap());
        let results: Vec<Result<SessionInfo, LoginError>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..60).map(|_| s.spawn(|| auth.login(HERE, "wrong", "x"))).collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let verified = results.iter().filter(|r| matches!(r, Err(LoginError::WrongPassword))).count();
        let refused = results.iter().filter(|r| matches!(r, Err(LoginError::LockedOut(_) | LoginError::Busy))).count();
        assert!(verified >= 1 && verified <= MAX_FAILURES as usize, "{verified} verified");
        assert_eq!(verified + refused, 60);
        assert_eq!(auth.limiter.lock().unwrap().verifying, 0, "a verification slot leaked");
        // The address is locked (its 5th failure has landed or is refused as one too many).
        for _ in 0..MAX_FAILURES {
            let _ = auth.login(HERE, "wrong", "x");
        }
        assert!(matches!(auth.login(HERE, "correct horse", "x"), Err(LoginError::LockedOut(_))));
        assert!(auth.login(THERE, "correct horse", "x").is_ok(), "another address was locked out");
    }

    /// Many addresses guessing once each reach the global ceiling: then every address waits,
    /// the right password too, until the window ends.
    #[test]
    fn many_addresses_reach_the_global_ceiling() {
        let hash = hash_password("correct horse").unwrap();
        let mut auth = Auth::new(&hash, Duration::from_secs(60)).unwrap();
        auth.lockout = Duration::from_millis(400);
        for k in 0..GLOBAL_MAX_FAILURES {
            let client = IpAddr::V4(std::net::Ipv4Addr::new(192, 168, (k / 250) as u8, (k % 250) as u8 + 1));
            assert_eq!(auth.login(client, "wrong", "x").unwrap_err(), LoginError::WrongPassword, "guess {k}");
        }
        let Err(LoginError::LockedOut(wait)) = auth.login(THERE, "correct horse", "x") else {
            panic!("no global lock")
        };
        std::thread::sleep(wait + Duration::from_millis(50));
        assert!(auth.login(THERE, "correct horse", "x").is_ok());
    }

    /// Sessions slide: each request extends one by the TTL, and one left idle longer ends
    /// (and its event stream with it). A lockout ends too, and then the right password works.
    #[test]
    fn idle_sessions_expire_and_a_lockout_ends() {
        let hash = hash_password("correct horse").unwrap();
        let mut auth = Auth::new(&hash, Duration::from_millis(1000)).unwrap();
        auth.lockout = Duration::from_millis(300);
        let s = auth.login(HERE, "correct horse", "ada").unwrap();
        let mut h = HeaderMap::new();
        h.insert(header::COOKIE, HeaderValue::from_str(&format!("{SESSION_COOKIE}={}", s.id)).unwrap());
        // Used every 400 ms for 1.6 s: alive past its first second.
        for _ in 0..4 {
            std::thread::sleep(Duration::from_millis(400));
            assert!(auth.session(&h).is_some(), "a session in use expired");
        }
        std::thread::sleep(Duration::from_millis(1500));
        assert!(!auth.is_open(&s.id), "an idle session stayed open");
        assert!(auth.session(&h).is_none());

        for _ in 0..MAX_FAILURES {
            assert_eq!(auth.login(HERE, "wrong", "x").unwrap_err(), LoginError::WrongPassword);
        }
        let Err(LoginError::LockedOut(wait)) = auth.login(HERE, "correct horse", "x") else { panic!("not locked out") };
        assert!(wait <= Duration::from_millis(300), "{wait:?}");
        std::thread::sleep(wait + Duration::from_millis(50));
        assert!(auth.login(HERE, "correct horse", "x").is_ok(), "still locked out after the lockout");
    }

    #[test]
    fn only_ip_addresses_localhost_and_the_public_names_are_hosts() {
        let with = |host: &str| {
            let mut h = HeaderMap::new();
            h.insert(header::HOST, HeaderValue::from_str(host).unwrap());
            h
        };
        let public = vec!["Console.Lab.Example".to_owned()];
        for ok in [
            "127.0.0.1:8080",
            "192.168.1.20:8080",
            "10.0.0.7",
            "[::1]:8080",
            "[fe80::1]",
            "localhost:8080",
            "console.lab.example",
            "CONSOLE.lab.example:443",
        ] {
            assert!(host_allowed(&with(ok), &public), "{ok} refused");
        }
        // A rebound domain, a look-alike, garbage ports and brackets, and no Host at all.
        for bad in [
            "evil.example:8080",
            "console.lab.example.evil.example",
            "127.0.0.1:80800",
            "[::1:8080",
            "[nothost]:80",
            "localhost:x",
        ] {
            assert!(!host_allowed(&with(bad), &public), "{bad} allowed");
        }
        assert!(!host_allowed(&HeaderMap::new(), &public));
        assert!(!host_allowed(&with("console.lab.example"), &[]));
    }

    #[test]
    fn cross_site_requests_are_told_apart() {
        let mut h = HeaderMap::new();
        h.insert(header::HOST, HeaderValue::from_static("127.0.0.1:8080"));
        assert_eq!(check_same_origin(&h, None), Ok(()));
        assert_eq!(check_same_origin(&h, Some("t")), Err(CrossSite::Token));
        h.insert(CSRF_HEADER, HeaderValue::from_static("t"));
        assert_eq!(check_same_origin(&h, Some("t")), Ok(()));
        h.insert(header::ORIGIN, HeaderValue::from_static("http://127.0.0.1:8080"));
        assert_eq!(check_same_origin(&h, Some("t")), Ok(()));
        h.insert(header::ORIGIN, HeaderValue::from_static("http://evil.example"));
        assert!(matches!(check_same_origin(&h, Some("t")), Err(CrossSite::ForeignOrigin(_))));
        h.remove(header::ORIGIN);
        h.insert("sec-fetch-site", HeaderValue::from_static("cross-site"));
        assert_eq!(check_same_origin(&h, Some("t")), Err(CrossSite::FetchSite));
    }
}
