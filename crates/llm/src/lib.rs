//! A client for OpenAI-compatible chat completions (OpenAI, vLLM, llama.cpp, Ollama...), for
//! the search prior's M answers and the approach's advice.
//!
//! - M answers come from one request with `n = M`; servers that ignore `n` (llama.cpp returns
//!   one choice) are topped up with concurrent single requests.
//! - Every request has a timeout; connection errors, 429 and 5xx are retried with exponential
//!   backoff; other 4xx and malformed JSON are not (they will not get better).
//! - Answers are cached on disk, keyed by SHA-256 of model, prompt and M, so repeating a
//!   mission or a benchmark costs nothing and works offline.

use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use serde_json::json;
use sha2::{Digest, Sha256};

/// M, the number of answers the paper asks the LLM for (and averages into the search prior).
pub const ANSWERS_M: usize = 20;

/// Where and how to ask.
#[derive(Debug, Clone, PartialEq)]
pub struct LlmConfig {
    /// Base URL including the version path, e.g. `http://workstation:8000/v1`.
    pub base_url: String,
    pub model: String,
    pub api_key: Option<String>,
    /// M, the number of answers.
    pub answers: usize,
    pub temperature: f64,
    pub max_tokens: u32,
    /// Per request.
    pub timeout: Duration,
    /// Retries after the first attempt.
    pub retries: u32,
    /// First backoff; doubles each retry.
    pub backoff: Duration,
    /// Answer cache folder; `None` disables the cache.
    pub cache_dir: Option<PathBuf>,
}

impl LlmConfig {
    /// Defaults for a server at `base_url` serving `model`.
    pub fn new(base_url: impl Into<String>, model: impl Into<String>) -> Self {
        Self {
            base_url: base_url.into(),
            model: model.into(),
            api_key: None,
            answers: ANSWERS_M,
            temperature: 1.0,
            max_tokens: 96,
            timeout: Duration::from_secs(30),
            retries: 3,
            backoff: Duration::from_millis(250),
            cache_dir: default_cache_dir(),
        }
    }

    /// From `SOCRATES_LLM_URL` (required), `SOCRATES_LLM_MODEL` (default `gpt-3.5-turbo`),
    /// `SOCRATES_LLM_KEY` or `OPENAI_API_KEY`, and `SOCRATES_LLM_CACHE`. `None` when no URL is
    /// set: no LLM is configured.
    pub fn from_env() -> Option<Self> {
        let url = std::env::var("SOCRATES_LLM_URL").ok().filter(|u| !u.trim().is_empty())?;
        let model = std::env::var("SOCRATES_LLM_MODEL").unwrap_or_else(|_| "gpt-3.5-turbo".into());
        let mut c = Self::new(url.trim().trim_end_matches('/'), model);
        c.api_key = std::env::var("SOCRATES_LLM_KEY").or_else(|_| std::env::var("OPENAI_API_KEY")).ok();
        if let Some(dir) = std::env::var_os("SOCRATES_LLM_CACHE") {
            c.cache_dir = Some(PathBuf::from(dir));
        }
        Some(c)
    }
}

fn default_cache_dir() -> Option<PathBuf> {
    Some(socrates_runtime::cache_dir()?.join("llm"))
}

/// Why the LLM gave no answers.
#[derive(Debug, thiserror::Error)]
pub enum LlmError {
    #[error("LLM unreachable at {url}: {message}")]
    Unreachable { url: String, message: String },
    #[error("LLM timed out after {0:?}")]
    Timeout(Duration),
    #[error("LLM server answered HTTP {status}: {body}")]
    Http { status: u16, body: String },
    #[error("LLM reply is not chat-completions JSON: {0}")]
    Malformed(String),
    #[error("LLM returned no usable answers")]
    Empty,
    #[error("HTTP client: {0}")]
    Client(String),
}

impl LlmError {
    fn retryable(&self) -> bool {
        match self {
            Self::Unreachable { .. } | Self::Timeout(_) => true,
            Self::Http { status, .. } => *status == 429 || *status >= 500,
            Self::Malformed(_) | Self::Empty | Self::Client(_) => false,
        }
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct CacheEntry {
    model: String,
    prompt: String,
    answers: Vec<String>,
}

/// An OpenAI-compatible chat client.
#[derive(Debug, Clone)]
pub struct ChatClient {
    config: LlmConfig,
    http: reqwest::Client,
}

/// Where answers came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Provenance {
    Cache,
    Server,
}

impl ChatClient {
    pub fn new(config: LlmConfig) -> Result<Self, LlmError> {
        socrates_runtime::install_crypto_provider();
        let http = reqwest::Client::builder()
            .timeout(config.timeout)
            .connect_timeout(config.timeout.min(Duration::from_secs(5)))
            .build()
            .map_err(|e| LlmError::Client(e.to_string()))?;
        Ok(Self { config, http })
    }

    pub fn config(&self) -> &LlmConfig {
        &self.config
    }

    fn cache_path(&self, prompt: &str) -> Option<PathBuf> {
        let dir = self.config.cache_dir.as_ref()?;
        let mut h = Sha256::new();
        h.update(self.config.model.as_bytes());
        h.update([0]);
        h.update(prompt.as_bytes());
        h.update([0]);
        h.update(self.config.answers.to_le_bytes());
        let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
        Some(dir.join(format!("{hex}.json")))
    }

    fn cached(&self, prompt: &str) -> Option<Vec<String>> {
        let path = self.cache_path(prompt)?;
        let bytes = std::fs::read(&path).ok()?;
        match serde_json::from_slice::<CacheEntry>(&bytes) {
            Ok(e) if e.prompt == prompt && e.model == self.config.model && !e.answers.is_empty() => Some(e.answers),
            Ok(_) => None,
            Err(e) => {
                tracing::warn!(path = %path.display(), "ignoring a corrupt LLM cache entry: {e}");
                None
            }
        }
    }

    fn store(&self, prompt: &str, answers: &[String]) {
        let Some(path) = self.cache_path(prompt) else { return };
        let entry =
            CacheEntry { model: self.config.model.clone(), prompt: prompt.to_owned(), answers: answers.to_vec() };
        let write = || -> std::io::Result<()> {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)?;
            }
            // Write then rename, so a crash never leaves half an entry.
            let tmp = path.with_extension(format!("tmp{}", std::process::id()));
            std::fs::write(&tmp, serde_json::to_vec_pretty(&entry).map_err(std::io::Error::other)?)?;
            std::fs::rename(&tmp, &path)
        };
        if let Err(e) = write() {
            tracing::warn!(path = %path.display(), "could not cache LLM answers: {e}");
        }
    }

    /// M answers to `prompt`, from the cache or the server.
    pub async fn answers(&self, prompt: &str) -> Result<(Vec<String>, Provenance), LlmError> {
        if let Some(a) = self.cached(prompt) {
            return Ok((a, Provenance::Cache));
        }
        let want = self.config.answers.max(1);
        let mut answers = self.request_with_retries(prompt, want).await?;
        // Servers that ignore `n`: top up with concurrent single requests.
        let mut rounds = 0;
        while answers.len() < want && rounds < 3 {
            rounds += 1;
            let missing = want - answers.len();
            let mut set = tokio::task::JoinSet::new();
            for _ in 0..missing {
                let (client, prompt) = (self.clone(), prompt.to_owned());
                set.spawn(async move { client.request_with_retries(&prompt, 1).await });
            }
            let mut got_any = false;
            while let Some(r) = set.join_next().await {
                if let Ok(Ok(mut a)) = r {
                    got_any |= !a.is_empty();
                    answers.append(&mut a);
                }
            }
            if !got_any {
                break;
            }
        }
        answers.truncate(want);
        if answers.is_empty() {
            return Err(LlmError::Empty);
        }
        self.store(prompt, &answers);
        Ok((answers, Provenance::Server))
    }

    async fn request_with_retries(&self, prompt: &str, n: usize) -> Result<Vec<String>, LlmError> {
        let mut delay = self.config.backoff;
        let mut attempt = 0;
        loop {
            match self.request(prompt, n).await {
                Ok(a) => return Ok(a),
                Err(e) if e.retryable() && attempt < self.config.retries => {
                    attempt += 1;
                    tracing::warn!(attempt, "LLM request failed, retrying in {delay:?}: {e}");
                    tokio::time::sleep(delay).await;
                    delay *= 2;
                }
                Err(e) => return Err(e),
            }
        }
    }

    async fn request(&self, prompt: &str, n: usize) -> Result<Vec<String>, LlmError> {
        let url = format!("{}/chat/completions", self.config.base_url);
        let body = json!({
            "model": self.config.model,
            "messages": [{"role": "user", "content": prompt}],
            "n": n,
            "temperature": self.config.temperature,
            "max_tokens": self.config.max_tokens,
        });
        let mut req = self.http.post(&url).json(&body);
        if let Some(k) = &self.config.api_key {
            req = req.bearer_auth(k);
        }
        let resp = req.send().await.map_err(|e| self.transport(&url, e))?;
        let status = resp.status();
        let text = resp.text().await.map_err(|e| self.transport(&url, e))?;
        if !status.is_success() {
            return Err(LlmError::Http { status: status.as_u16(), body: text.chars().take(300).collect() });
        }
        parse_choices(&text)
    }

    fn transport(&self, url: &str, e: reqwest::Error) -> LlmError {
        if e.is_timeout() {
            LlmError::Timeout(self.config.timeout)
        } else {
            LlmError::Unreachable { url: url.to_owned(), message: e.to_string() }
        }
    }
}

/// `choices[].message.content` of a chat-completions reply; empty answers dropped.
pub fn parse_choices(text: &str) -> Result<Vec<String>, LlmError> {
    #[derive(Deserialize)]
    struct Reply {
        choices: Vec<Choice>,
    }
    #[derive(Deserialize)]
    struct Choice {
        message: ChatMessage,
    }
    #[derive(Deserialize)]
    struct ChatMessage {
        #[serde(default)]
        content: Option<String>,
    }
    let r: Reply = serde_json::from_str(text).map_err(|e| LlmError::Malformed(e.to_string()))?;
    Ok(r.choices
        .into_iter()
        .filter_map(|c| c.message.content)
        .map(|s| s.trim().to_owned())
        .filter(|s| !s.is_empty())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_choices_and_rejects_garbage() {
        let ok = r#"{"choices":[{"message":{"role":"assistant","content":" In the kitchen. "}},{"message":{"content":""}}]}"#;
        assert_eq!(parse_choices(ok).unwrap_or_default(), vec!["In the kitchen.".to_owned()]);
        assert!(matches!(parse_choices("<html>"), Err(LlmError::Malformed(_))));
        assert!(matches!(parse_choices(r#"{"error":"x"}"#), Err(LlmError::Malformed(_))));
    }

    #[test]
    fn only_transient_errors_are_retried() {
        assert!(LlmError::Http { status: 503, body: String::new() }.retryable());
        assert!(LlmError::Http { status: 429, body: String::new() }.retryable());
        assert!(!LlmError::Http { status: 401, body: String::new() }.retryable());
        assert!(!LlmError::Malformed(String::new()).retryable());
    }
}
