//! The LLM client and the prior engine against a local HTTP server that speaks the OpenAI
//! chat-completions JSON (a stand-in for a cloud LLM or vLLM / llama.cpp, which cannot run
//! here): M answers in one request or topped up when `n` is ignored, the disk cache, retries on
//! 5xx, no retry on malformed JSON, an unreachable server, a hanging one, off-topic answers.
//! The prior tests need `SOCRATES_EMBEDDINGS` and `ORT_DYLIB_PATH` (set by `.ci/run`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{json, Value};
use socrates_llm::{ChatClient, LlmConfig, LlmError, Provenance};
use socrates_map::AnnotatedMap;
use socrates_proto::PriorSource;
use socrates_search::service::PriorEngine;
use socrates_vision::embed::SentenceEmbedder;
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    /// Honours `n` with answers naming the kitchen.
    Kitchen,
    /// Ignores `n`: one choice per request.
    OneChoice,
    /// 503 on the first request, then answers.
    FailOnce,
    Garbage,
    Hang,
    OffTopic,
}

struct Server {
    url: String,
    requests: Arc<AtomicUsize>,
    bodies: Arc<Mutex<Vec<Value>>>,
}

async fn server(mode: Mode) -> Server {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}/v1", listener.local_addr().unwrap());
    let requests = Arc::new(AtomicUsize::new(0));
    let bodies = Arc::new(Mutex::new(Vec::new()));
    let (count, log) = (requests.clone(), bodies.clone());
    tokio::spawn(async move {
        loop {
            let Ok((stream, _)) = listener.accept().await else { return };
            let (count, log) = (count.clone(), log.clone());
            tokio::spawn(async move {
                let mut reader = BufReader::new(stream);
                let mut line = String::new();
                reader.read_line(&mut line).await.unwrap();
                // A panic here would end this task, not the test: a request to any other path is
                // answered 404, which the client reports, so the test that made it fails.
                let wrong_path = !line.starts_with("POST /v1/chat/completions");
                let mut len = 0;
                loop {
                    line.clear();
                    reader.read_line(&mut line).await.unwrap();
                    if line == "\r\n" || line.is_empty() {
                        break;
                    }
                    if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
                        len = v.trim().parse().unwrap();
                    }
                }
                let mut body = vec![0u8; len];
                reader.read_exact(&mut body).await.unwrap();
                let json: Value = serde_json::from_slice(&body).unwrap();
                let n = json["n"].as_u64().unwrap_or(1) as usize;
                log.lock().unwrap().push(json);
                let k = count.fetch_add(1, Ordering::SeqCst);
                let choice = |text: &str| json!({"index": 0, "message": {"role": "assistant", "content": text}});
                let (status, reply) = match mode {
                    _ if wrong_path => (404, "no such endpoint".to_owned()),
                    Mode::Kitchen => {
                        (200, json!({"choices": vec![choice("X is probably in the kitchen, cooking."); n]}).to_string())
                    }
                    Mode::OneChoice => {
                        (200, json!({"choices": [choice(&format!("In the kitchen ({k})."))]}).to_string())
                    }
                    Mode::FailOnce if k == 0 => (503, "overloaded".to_owned()),
                    Mode::FailOnce => (200, json!({"choices": vec![choice("The kitchen."); n]}).to_string()),
                    Mode::Garbage => (200, "<html>not json</html>".to_owned()),
                    Mode::Hang => {
                        tokio::time::sleep(Duration::from_secs(30)).await;
                        return;
                    }
                    Mode::OffTopic => (200, json!({"choices": vec![choice("Bananas are yellow. 42."); n]}).to_string()),
                };
                let mut stream = reader.into_inner();
                let head = format!(
                    "HTTP/1.1 {status} X\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n\r\n",
                    reply.len()
                );
                let _ = stream.write_all(head.as_bytes()).await;
                let _ = stream.write_all(reply.as_bytes()).await;
            });
        }
    });
    Server { url, requests, bodies }
}

fn config(url: &str, cache: Option<&std::path::Path>) -> LlmConfig {
    let mut c = LlmConfig::new(url, "test-model");
    c.answers = 20;
    c.timeout = Duration::from_millis(800);
    c.retries = 2;
    c.backoff = Duration::from_millis(20);
    c.cache_dir = cache.map(|p| p.to_path_buf());
    c
}

#[tokio::test]
async fn twenty_answers_in_one_request_then_from_the_cache() {
    let s = server(Mode::Kitchen).await;
    let dir = tempfile::tempdir().unwrap();
    let client = ChatClient::new(config(&s.url, Some(dir.path()))).unwrap();
    let prompt =
        "The house is composed of kitchen, and bedroom. X is a dad but not always. Where can I find X in the house?";
    let (answers, from) = client.answers(prompt).await.unwrap();
    assert_eq!((answers.len(), from), (20, Provenance::Server));
    assert_eq!(s.requests.load(Ordering::SeqCst), 1);
    let body = s.bodies.lock().unwrap()[0].clone();
    assert_eq!(body["model"], "test-model");
    assert_eq!(body["n"], 20);
    assert_eq!(body["messages"][0]["content"], prompt);
    // A repeated mission costs nothing, even with a new client.
    let again = ChatClient::new(config(&s.url, Some(dir.path()))).unwrap();
    let (cached, from) = again.answers(prompt).await.unwrap();
    assert_eq!((cached, from), (answers, Provenance::Cache));
    assert_eq!(s.requests.load(Ordering::SeqCst), 1);
    // Another prompt is another entry.
    again.answers("another prompt").await.unwrap();
    assert_eq!(s.requests.load(Ordering::SeqCst), 2);
}

#[tokio::test]
async fn a_server_that_ignores_n_is_topped_up_concurrently() {
    let s = server(Mode::OneChoice).await;
    let client = ChatClient::new(config(&s.url, None)).unwrap();
    let (answers, _) = client.answers("p").await.unwrap();
    assert_eq!(answers.len(), 20);
    assert_eq!(s.requests.load(Ordering::SeqCst), 20);
}

#[tokio::test]
async fn a_503_is_retried_and_garbage_is_not() {
    let s = server(Mode::FailOnce).await;
    let client = ChatClient::new(config(&s.url, None)).unwrap();
    assert_eq!(client.answers("p").await.unwrap().0.len(), 20);
    assert_eq!(s.requests.load(Ordering::SeqCst), 2);

    let g = server(Mode::Garbage).await;
    let client = ChatClient::new(config(&g.url, None)).unwrap();
    assert!(matches!(client.answers("p").await, Err(LlmError::Malformed(_))));
    assert_eq!(g.requests.load(Ordering::SeqCst), 1, "malformed JSON is not retried");
}

#[tokio::test]
async fn unreachable_and_hanging_servers_are_typed_errors() {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let client = ChatClient::new(config(&format!("http://127.0.0.1:{port}/v1"), None)).unwrap();
    assert!(matches!(client.answers("p").await, Err(LlmError::Unreachable { .. })));

    let h = server(Mode::Hang).await;
    let client = ChatClient::new(config(&h.url, None)).unwrap();
    let started = std::time::Instant::now();
    assert!(matches!(client.answers("p").await, Err(LlmError::Timeout(_))));
    // Three attempts of 0.8 s plus backoff, not 30 s.
    assert!(started.elapsed() < Duration::from_secs(5), "{:?}", started.elapsed());
    assert_eq!(h.requests.load(Ordering::SeqCst), 3);
}

fn house() -> AnnotatedMap {
    AnnotatedMap::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/house")).unwrap()
}

fn engine(url: Option<&str>) -> PriorEngine {
    let embedder = Arc::new(SentenceEmbedder::from_env().expect("SOCRATES_EMBEDDINGS: run the tests through .ci/run"));
    PriorEngine {
        embedder: Some(embedder),
        llm: url.map(|u| ChatClient::new(config(u, None)).unwrap()),
        ..Default::default()
    }
}

fn argmax(p: &[f64]) -> usize {
    p.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_llm_prior_follows_the_answers_and_falls_back_when_they_are_useless() {
    let map = house();
    let kitchen = map.labels().iter().position(|l| *l == "kitchen").unwrap();

    let s = server(Mode::Kitchen).await;
    let r = engine(Some(&s.url)).prior(&map, "kids and preparing for bed").await;
    // The LLM said kitchen, so the prior says kitchen, whatever the clue's words suggest.
    assert_eq!(r.prior.source, PriorSource::Llm);
    assert_eq!(argmax(&r.prior.p), kitchen, "{:?}", r.prior.p);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    let body = s.bodies.lock().unwrap()[0].clone();
    let prompt = body["messages"][0]["content"].as_str().unwrap().to_owned();
    assert!(prompt.starts_with("The house is composed of kitchen, living room with TV, and bedroom."), "{prompt}");
    assert!(prompt.contains("X is a kids and preparing for bed but not always. Where can I find X in the house?"));

    // Off-topic text: the embedding prior, with a warning.
    let o = server(Mode::OffTopic).await;
    let r = engine(Some(&o.url)).prior(&map, "kids and preparing for bed").await;
    assert_eq!(r.prior.source, PriorSource::Embedding);
    assert!(r.warnings.iter().any(|w| w.contains("off-topic")), "{:?}", r.warnings);
    assert_eq!(map.labels()[argmax(&r.prior.p)], "bedroom");

    // An LLM that is down never aborts anything.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let r = engine(Some(&format!("http://127.0.0.1:{port}/v1"))).prior(&map, "dad and cooking for dinner").await;
    assert_eq!(r.prior.source, PriorSource::Embedding);
    assert!(r.warnings.iter().any(|w| w.contains("LLM failed")), "{:?}", r.warnings);
    assert_eq!(argmax(&r.prior.p), kitchen);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_embedding_prior_ranks_the_paper_clues_and_missing_models_are_named() {
    let map = house();
    let e = engine(None);
    for (clue, want) in [
        ("dad and cooking for dinner", "kitchen"),
        ("kids and preparing for bed", "bedroom"),
        ("grandma and watching TV", "living room with TV"),
    ] {
        let r = e.prior(&map, clue).await;
        assert_eq!(r.prior.source, PriorSource::Embedding);
        assert_eq!(map.labels()[argmax(&r.prior.p)], want, "{clue}: {:?}", r.prior.p);
        assert!(r.prior.p.iter().all(|p| (0.0..=1.0).contains(p)));
    }
    // The office, where the role word ("employee", "employer", "staff") resembles "office desks"
    // and only the activity tells the areas apart: the activity's grams outvote it.
    let office =
        AnnotatedMap::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/office")).unwrap();
    for (clue, want) in [("employer and doing a meeting", "meeting room"), ("staff and taking a rest", "break room")] {
        let r = e.prior(&office, clue).await;
        let labels = office.labels();
        assert_eq!(labels[argmax(&r.prior.p)], want, "{clue}: {:?}", r.prior.p);
        let desks = labels.iter().position(|l| *l == "office desks").unwrap();
        assert!(r.prior.p[desks] < 0.5, "{clue}: the desks keep {:.2}", r.prior.p[desks]);
    }
    // No embedder: uniform, said out loud.
    let r = PriorEngine::default().prior(&map, "dad").await;
    assert_eq!(r.prior.source, PriorSource::Uniform);
    assert!(!r.warnings.is_empty());
    // A folder without the model names the file.
    let dir = tempfile::tempdir().unwrap();
    let err = SentenceEmbedder::load(dir.path()).unwrap_err().to_string();
    assert!(err.contains("model.onnx"), "{err}");
}

#[test]
fn llm_answers_that_name_an_area_count_for_it_and_the_prior_is_a_distribution_with_a_floor() {
    use socrates_search::prior::{self, Calibration};
    let emb = SentenceEmbedder::from_env().expect("SOCRATES_EMBEDDINGS: run the tests through .ci/run");
    let labels = ["reception", "waiting room", "patient ward", "nurses' station", "pharmacy", "operating theatre"];
    // Twenty answers naming the waiting room: n-gram similarity alone let "room" and
    // "station" pull other areas up; a named area now takes the vote.
    let answers: Vec<String> = (0..20)
        .map(|k| match k % 3 {
            0 => "X is most likely in the Waiting Room.".to_owned(),
            1 => "Probably in the waiting rooms, reading a magazine.".to_owned(),
            _ => "The waiting room, since they wait for the nurse.".to_owned(),
        })
        .collect();
    let c = Calibration::default();
    let p = prior::from_answers(&emb, &labels, &answers, &c).unwrap().p;
    assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{p:?}");
    let floor = c.uniform_mix / labels.len() as f64;
    assert!((p[1] - (1.0 - c.uniform_mix + floor)).abs() < 1e-9, "{p:?}");
    for (i, v) in p.iter().enumerate().filter(|(i, _)| *i != 1) {
        assert!((v - floor).abs() < 1e-9, "{}: {v} ({p:?})", labels[i]);
    }
    // Answers that name nothing still go by similarity, and keep every area above the floor.
    let vague: Vec<String> = (0..20).map(|_| "somewhere they can get their medicine".to_owned()).collect();
    let p = prior::from_answers(&emb, &labels, &vague, &c).unwrap().p;
    assert_eq!(argmax(&p), 4, "{p:?}");
    assert!(p.iter().all(|&v| v >= floor - 1e-12), "{p:?}");
}
