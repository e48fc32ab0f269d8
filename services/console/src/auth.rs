//! Access control: one operator password (stored only as an Argon2id hash), server-side
//! sessions in an `HttpOnly; SameSite=Strict` cookie, a per-session CSRF token that every
//! state-changing request must echo in a header, an `Origin` check, and a back-off on failed
//! logins.

use std::collections::HashMap;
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

/// Consecutive failed logins after which logins are refused for [`LOCKOUT`].
pub const MAX_FAILURES: u32 = 5;
/// How long logins are refused after [`MAX_FAILURES`] failures.
pub const LOCKOUT: Duration = Duration::from_secs(30);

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
    /// Too many failures: try again after this long.
    LockedOut(Duration),
}

#[derive(Debug, Default)]
struct Failures {
    count: u32,
    locked_until: Option<Instant>,
}

/// Password check and session store.
#[derive(Debug)]
pub struct Auth {
    hash: String,
    ttl: Duration,
    /// [`LOCKOUT`] (shorter in the tests, so its end can be waited for).
    lockout: Duration,
    sessions: Mutex<HashMap<String, SessionInfo>>,
    failures: Mutex<Failures>,
}

impl Auth {
    /// `password_hash`: an Argon2 PHC string; sessions live `ttl` after their last use.
    pub fn new(password_hash: &str, ttl: Duration) -> Result<Self, AuthError> {
        PasswordHash::new(password_hash).map_err(|e| AuthError::BadHash(e.to_string()))?;
        Ok(Self {
            hash: password_hash.to_owned(),
            ttl,
            lockout: LOCKOUT,
            sessions: Mutex::new(HashMap::new()),
            failures: Mutex::new(Failures::default()),
        })
    }

    /// Checks the password (slow on purpose: call off the async workers) and opens a session.
    pub fn login(&self, password: &str, user: &str) -> Result<SessionInfo, LoginError> {
        let now = Instant::now();
        {
            let f = self.failures.lock().unwrap_or_else(|p| p.into_inner());
            if let Some(until) = f.locked_until.filter(|u| *u > now) {
                return Err(LoginError::LockedOut(until - now));
            }
        }
        let ok = PasswordHash::new(&self.hash)
            .map(|h| Argon2::default().verify_password(password.as_bytes(), &h).is_ok())
            .unwrap_or(false);
        let mut f = self.failures.lock().unwrap_or_else(|p| p.into_inner());
        if !ok {
            f.count += 1;
            if f.count >= MAX_FAILURES {
                f.count = 0;
                f.locked_until = Some(now + self.lockout);
            }
            return Err(LoginError::WrongPassword);
        }
        f.count = 0;
        drop(f);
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

    #[test]
    fn the_hash_verifies_only_its_password_and_failures_lock_out() {
        let hash = hash_password("correct horse").unwrap();
        assert!(hash.starts_with("$argon2id$"), "{hash}");
        assert!(!hash.contains("correct horse"));
        assert!(Auth::new("plain text", Duration::from_secs(60)).is_err());
        let auth = Auth::new(&hash, Duration::from_secs(60)).unwrap();
        let s = auth.login("correct horse", " ada ").unwrap();
        assert_eq!(s.user, "ada");
        let mut h = HeaderMap::new();
        h.insert(header::COOKIE, HeaderValue::from_str(&format!("a=b; {SESSION_COOKIE}={}", s.id)).unwrap());
        assert_eq!(auth.session(&h).unwrap().csrf, s.csrf);
        auth.logout(&s.id);
        assert!(auth.session(&h).is_none());
        for _ in 0..MAX_FAILURES {
            assert_eq!(auth.login("wrong", "x").unwrap_err(), LoginError::WrongPassword);
        }
        // Locked out: even the right password waits.
        assert!(matches!(auth.login("correct horse", "x"), Err(LoginError::LockedOut(_))));
    }

    /// Sessions slide: each request extends one by the TTL, and one left idle longer ends
    /// (and its event stream with it). A lockout ends too, and then the right password works.
    #[test]
    fn idle_sessions_expire_and_a_lockout_ends() {
        let hash = hash_password("correct horse").unwrap();
        let mut auth = Auth::new(&hash, Duration::from_millis(1000)).unwrap();
        auth.lockout = Duration::from_millis(300);
        let s = auth.login("correct horse", "ada").unwrap();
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
            assert_eq!(auth.login("wrong", "x").unwrap_err(), LoginError::WrongPassword);
        }
        let Err(LoginError::LockedOut(wait)) = auth.login("correct horse", "x") else { panic!("not locked out") };
        assert!(wait <= Duration::from_millis(300), "{wait:?}");
        std::thread::sleep(wait + Duration::from_millis(50));
        assert!(auth.login("correct horse", "x").is_ok(), "still locked out after the lockout");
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
