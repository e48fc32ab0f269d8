//! A vision-language model behind an OpenAI-compatible chat-completions endpoint: what a GPU
//! workstation serving a VLM with vLLM, llama.cpp or Ollama offers. The appearance question is
//! the paper's VQA prompt, "Is a person [appearance]?", asked about the person's crop and read
//! as yes/no (with the answer's log-probability as the score when the server returns it); the
//! caption is a one-sentence description. Detection and gaze, which a chat model cannot give as
//! boxes and angles, come from the offline models when they are loaded.

use std::io::Cursor;
use std::sync::Arc;
use std::time::Duration;

use base64::Engine;
use image::RgbImage;
use serde_json::{json, Value};
use socrates_proto::{
    AppearanceAnswer, BoundingBox, Evidence, Gaze, PerceptionError, PerceptionErrorKind, PerceptionInput,
    PersonDetection,
};

use crate::appearance::T_C;
use crate::backend::PerceptionBackend;
use crate::offline::OfflineBackend;

/// How to reach the VLM.
#[derive(Debug, Clone, PartialEq)]
pub struct VlmConfig {
    /// Base URL, e.g. `http://workstation:8000/v1` (`/chat/completions` is appended).
    pub base_url: String,
    /// Model name the server knows.
    pub model: String,
    /// Bearer token, if the server wants one.
    pub api_key: Option<String>,
    pub timeout: Duration,
}

/// The VLM backend.
#[derive(Debug)]
pub struct VlmBackend {
    config: VlmConfig,
    http: reqwest::blocking::Client,
    offline: Option<Arc<OfflineBackend>>,
}

fn perr(kind: PerceptionErrorKind, message: impl Into<String>) -> PerceptionError {
    PerceptionError { kind, message: message.into() }
}

impl VlmBackend {
    /// A client for `config`; `offline` supplies detection, gaze and person boxes.
    pub fn new(config: VlmConfig, offline: Option<Arc<OfflineBackend>>) -> Result<Self, PerceptionError> {
        socrates_runtime::install_crypto_provider();
        let http = reqwest::blocking::Client::builder()
            .timeout(config.timeout)
            .build()
            .map_err(|e| perr(PerceptionErrorKind::Backend, format!("HTTP client: {e}")))?;
        Ok(Self { config, http, offline })
    }

    /// Sends one chat turn with `prompt` and the image; returns the text and, when present, the
    /// log-probability of the first token.
    fn chat(&self, prompt: &str, img: &RgbImage, max_tokens: u32) -> Result<(String, Option<f64>), PerceptionError> {
        let mut jpeg = Vec::new();
        img.write_to(&mut Cursor::new(&mut jpeg), image::ImageFormat::Jpeg)
            .map_err(|e| perr(PerceptionErrorKind::Backend, format!("encoding the image: {e}")))?;
        let data_url = format!("data:image/jpeg;base64,{}", base64::engine::general_purpose::STANDARD.encode(&jpeg));
        let body = json!({
            "model": self.config.model,
            "temperature": 0,
            "max_tokens": max_tokens,
            "logprobs": true,
            "top_logprobs": 5,
            "messages": [{
                "role": "user",
                "content": [
                    {"type": "text", "text": prompt},
                    {"type": "image_url", "image_url": {"url": data_url}}
                ]
            }]
        });
        let url = format!("{}/chat/completions", self.config.base_url.trim_end_matches('/'));
        let mut req = self.http.post(&url).json(&body);
        if let Some(key) = &self.config.api_key {
            req = req.bearer_auth(key);
        }
        let resp = req.send().map_err(|e| perr(PerceptionErrorKind::Backend, format!("VLM at {url}: {e}")))?;
        let status = resp.status();
        let text = resp.text().map_err(|e| perr(PerceptionErrorKind::Backend, format!("VLM reply: {e}")))?;
        if !status.is_success() {
            return Err(perr(PerceptionErrorKind::Backend, format!("VLM answered HTTP {status}: {}", truncate(&text))));
        }
        parse_chat(&text)
    }
}

fn truncate(s: &str) -> String {
    s.chars().take(200).collect()
}

/// Reads a chat-completions reply: the first choice's text, and the first token's logprob.
pub fn parse_chat(body: &str) -> Result<(String, Option<f64>), PerceptionError> {
    let v: Value = serde_json::from_str(body)
        .map_err(|e| perr(PerceptionErrorKind::Backend, format!("VLM reply is not JSON ({e}): {}", truncate(body))))?;
    let choice = v
        .get("choices")
        .and_then(|c| c.get(0))
        .ok_or_else(|| perr(PerceptionErrorKind::Backend, format!("VLM reply has no choices: {}", truncate(body))))?;
    let text = choice
        .pointer("/message/content")
        .and_then(Value::as_str)
        .ok_or_else(|| perr(PerceptionErrorKind::Backend, "VLM reply has no message content"))?
        .trim()
        .to_owned();
    let logprob = choice.pointer("/logprobs/content/0/logprob").and_then(Value::as_f64);
    Ok((text, logprob))
}

/// Yes/no from an answer's first word; `None` when it is neither.
pub fn yes_no(text: &str) -> Option<bool> {
    let first: String = text.trim().chars().take_while(|c| c.is_alphabetic()).collect::<String>().to_lowercase();
    match first.as_str() {
        "yes" => Some(true),
        "no" => Some(false),
        _ => None,
    }
}

impl PerceptionBackend for VlmBackend {
    fn name(&self) -> &'static str {
        "vlm"
    }

    fn detect(&self, input: &PerceptionInput) -> Result<Vec<PersonDetection>, PerceptionError> {
        crate::backend::borrowed_offline(self.offline.as_deref(), "VLM", "detects people")?.detect(input)
    }

    fn appearance(
        &self,
        input: &PerceptionInput,
        person: Option<&BoundingBox>,
        appearance: &str,
    ) -> Result<AppearanceAnswer, PerceptionError> {
        let text = crate::backend::checked_text(appearance)?;
        let (crop, bbox) = crate::backend::person_crop(input, person, self.offline.as_deref())?;
        let prompt = format!("Is a person {text}? Answer yes or no.");
        let (answer, logprob) = self.chat(&prompt, &crop, 3)?;
        let yes = yes_no(&answer).ok_or_else(|| {
            perr(PerceptionErrorKind::Backend, format!("VLM answered neither yes nor no: {}", truncate(&answer)))
        })?;
        // The probability of the answer given, when the server reports it; else a firm 0.9.
        let p_answer = logprob.map(f64::exp).unwrap_or(0.9).clamp(0.0, 1.0) as f32;
        let score = if yes { p_answer } else { 1.0 - p_answer };
        Ok(AppearanceAnswer {
            matches: score >= T_C,
            score,
            bbox,
            evidence: vec![Evidence {
                attribute: "vqa".into(),
                wanted: prompt,
                measured: answer,
                region: if bbox.is_some() { "person crop" } else { "whole image" }.into(),
                score,
                verifiable: true,
            }],
            signature: None,
        })
    }

    fn caption(
        &self,
        input: &PerceptionInput,
        person: Option<&BoundingBox>,
        area: Option<&str>,
    ) -> Result<String, PerceptionError> {
        let (crop, _) = crate::backend::person_crop(input, person, self.offline.as_deref())?;
        let (text, _) = self.chat(
            "Describe this person in one short sentence: clothing colours, hair, posture, and whether they look at the camera.",
            &crop,
            60,
        )?;
        let sentence = text.trim_end_matches('.').to_owned();
        Ok(match area {
            Some(a) => format!("{sentence}, in the {a}"),
            None => sentence,
        })
    }

    fn gaze(&self, input: &PerceptionInput, person: Option<&BoundingBox>) -> Result<Option<Gaze>, PerceptionError> {
        crate::backend::borrowed_offline(self.offline.as_deref(), "VLM", "reads gaze")?.gaze(input, person)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn reads_answers_and_logprobs() {
        let body = r#"{"choices":[{"message":{"role":"assistant","content":" Yes."},"logprobs":{"content":[{"token":"Yes","logprob":-0.105}]}}]}"#;
        let (text, lp) = parse_chat(body).unwrap();
        assert_eq!(yes_no(&text), Some(true));
        assert!((lp.unwrap() + 0.105).abs() < 1e-9);
        assert_eq!(yes_no("No, the shirt is red"), Some(false));
        assert_eq!(yes_no("Maybe"), None);
        assert!(parse_chat("<html>502</html>").is_err());
        assert!(parse_chat(r#"{"choices":[]}"#).is_err());
    }
}
