//! The VLM backend against a local HTTP server that speaks the OpenAI chat-completions JSON
//! (a stand-in for vLLM / llama.cpp / Ollama on a GPU workstation, which cannot run here): the
//! request carries the paper's prompt and the image as a data URL; yes/no answers and
//! log-probabilities come back as answers and scores; malformed replies, HTTP errors, a dead
//! server and a hanging one are typed backend errors.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::Value;
use socrates_perception::vlm::{VlmBackend, VlmConfig};
use socrates_perception::PerceptionBackend;
use socrates_proto::{BoundingBox, Image, ImageEncoding, PerceptionErrorKind, PerceptionInput};

#[derive(Clone, Copy)]
enum Mode {
    /// Answers "Yes" when the prompt mentions white, "No" otherwise, with logprob -0.1.
    Answer,
    Garbage,
    ServerError,
    Hang,
}

/// Serves `n` requests; records the JSON bodies it received.
fn server(mode: Mode, n: usize) -> (String, Arc<Mutex<Vec<Value>>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/v1", listener.local_addr().unwrap());
    let seen = Arc::new(Mutex::new(Vec::new()));
    let log = seen.clone();
    std::thread::spawn(move || {
        for stream in listener.incoming().take(n) {
            let mut stream = stream.unwrap();
            let mut reader = BufReader::new(stream.try_clone().unwrap());
            let mut len = 0usize;
            let mut line = String::new();
            let mut request_line = String::new();
            reader.read_line(&mut request_line).unwrap();
            loop {
                line.clear();
                reader.read_line(&mut line).unwrap();
                if line == "\r\n" || line.is_empty() {
                    break;
                }
                if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
                    len = v.trim().parse().unwrap();
                }
            }
            let mut body = vec![0u8; len];
            reader.read_exact(&mut body).unwrap();
            // A panic here would end the server thread, not the test: a request to any other
            // path is answered 404, which the backend reports, so the test that made it fails.
            let wrong_path = !request_line.starts_with("POST /v1/chat/completions");
            let json: Value = serde_json::from_slice(&body).unwrap();
            let prompt = json.pointer("/messages/0/content/0/text").and_then(Value::as_str).unwrap_or("").to_owned();
            log.lock().unwrap().push(json);
            let (status, reply) = match mode {
                _ if wrong_path => ("404 Not Found", r#"{"error":"no such endpoint"}"#.to_owned()),
                Mode::Answer => {
                    let word = if prompt.contains("white") { "Yes" } else { "No" };
                    let content = if prompt.starts_with("Describe") {
                        "A person in a white shirt with black hair."
                    } else {
                        word
                    };
                    let r = serde_json::json!({
                        "id": "chatcmpl-1", "object": "chat.completion", "model": "test-vlm",
                        "choices": [{"index": 0, "finish_reason": "stop",
                            "message": {"role": "assistant", "content": content},
                            "logprobs": {"content": [{"token": word, "logprob": -0.1, "top_logprobs": []}]}}]
                    });
                    ("200 OK", r.to_string())
                }
                Mode::Garbage => ("200 OK", "this is not json".to_owned()),
                Mode::ServerError => ("500 Internal Server Error", r#"{"error":"out of memory"}"#.to_owned()),
                Mode::Hang => {
                    std::thread::sleep(Duration::from_secs(3));
                    ("200 OK", "{}".to_owned())
                }
            };
            let _ = write!(
                stream,
                "HTTP/1.1 {status}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{reply}",
                reply.len()
            );
        }
    });
    (url, seen)
}

fn backend(url: &str, timeout: Duration) -> VlmBackend {
    let config = VlmConfig { base_url: url.to_owned(), model: "test-vlm".into(), api_key: Some("k".into()), timeout };
    VlmBackend::new(config, None).unwrap()
}

fn photo() -> PerceptionInput {
    let img = image::RgbImage::from_pixel(64, 96, image::Rgb([240, 240, 240]));
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).unwrap();
    PerceptionInput { image: Image { encoding: ImageEncoding::Png, width: 64, height: 96, data: png }, sim_truth: None }
}

#[test]
fn asks_the_papers_question_with_the_image_and_reads_the_answer() {
    let (url, seen) = server(Mode::Answer, 3);
    let vlm = backend(&url, Duration::from_secs(5));
    let person = BoundingBox { x1: 10.0, y1: 10.0, x2: 50.0, y2: 90.0 };
    let yes = vlm.appearance(&photo(), Some(&person), "wearing a white shirt with black hair").unwrap();
    assert!(yes.matches);
    assert!((yes.score - (-0.1f32).exp()).abs() < 1e-4, "score from the logprob: {}", yes.score);
    assert_eq!(yes.bbox, Some(person));
    let no = vlm.appearance(&photo(), None, "wearing a red coat").unwrap();
    assert!(!no.matches && no.score < 0.2);
    let caption = vlm.caption(&photo(), None, Some("kitchen")).unwrap();
    assert_eq!(caption, "A person in a white shirt with black hair, in the kitchen");

    let bodies = seen.lock().unwrap();
    let first = &bodies[0];
    assert_eq!(first["model"], "test-vlm");
    assert_eq!(
        first.pointer("/messages/0/content/0/text").unwrap(),
        "Is a person wearing a white shirt with black hair? Answer yes or no."
    );
    let url = first.pointer("/messages/0/content/1/image_url/url").unwrap().as_str().unwrap();
    assert!(url.starts_with("data:image/jpeg;base64,"), "image sent as a data URL");
    // The crop of the person box was sent, not the whole photo.
    use base64::Engine;
    let jpeg = base64::engine::general_purpose::STANDARD.decode(&url["data:image/jpeg;base64,".len()..]).unwrap();
    let sent = image::load_from_memory(&jpeg).unwrap();
    assert_eq!((sent.width(), sent.height()), (40, 80));
}

#[test]
fn malformed_replies_http_errors_dead_and_hanging_servers_are_backend_errors() {
    for mode in [Mode::Garbage, Mode::ServerError] {
        let (url, _) = server(mode, 1);
        let err = backend(&url, Duration::from_secs(5)).appearance(&photo(), None, "a white shirt").unwrap_err();
        assert_eq!(err.kind, PerceptionErrorKind::Backend, "{}", err.message);
    }
    // Nobody listening.
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let err = backend(&format!("http://127.0.0.1:{port}/v1"), Duration::from_secs(2))
        .appearance(&photo(), None, "a white shirt")
        .unwrap_err();
    assert_eq!(err.kind, PerceptionErrorKind::Backend);
    // A server slower than the timeout.
    let (url, _) = server(Mode::Hang, 1);
    let started = std::time::Instant::now();
    let err = backend(&url, Duration::from_millis(500)).appearance(&photo(), None, "a white shirt").unwrap_err();
    assert_eq!(err.kind, PerceptionErrorKind::Backend);
    assert!(started.elapsed() < Duration::from_secs(2), "timeout not honoured");
    // Empty text never reaches the server.
    let (url, seen) = server(Mode::Answer, 1);
    let err = backend(&url, Duration::from_secs(1)).appearance(&photo(), None, "  ").unwrap_err();
    assert_eq!(err.kind, PerceptionErrorKind::BadText);
    assert!(seen.lock().unwrap().is_empty());
    // Without offline models there is no detector, and the error says so.
    let err = backend(&url, Duration::from_secs(1)).detect(&photo()).unwrap_err();
    assert!(err.message.contains("offline models"));
}
