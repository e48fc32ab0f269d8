//! The offline models on real labelled photos. Needs `SOCRATES_MODELS` (the model folder),
//! `SOCRATES_DATA` (the labelled photos) and `ORT_DYLIB_PATH` (ONNX Runtime); `.ci/run` sets all
//! three. Without them these tests fail and say which variable is missing.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use socrates_perception::{eval, image_io, onnx, service, OfflineBackend};
use socrates_proto::{Image, ImageEncoding, PerceptionInput, PerceptionReply, PerceptionRequest};

fn env_dir(var: &str) -> PathBuf {
    let v = std::env::var_os(var)
        .unwrap_or_else(|| panic!("{var} is not set: run the tests through .ci/run, or see the README"));
    PathBuf::from(v)
}

fn backend() -> OfflineBackend {
    env_dir("ORT_DYLIB_PATH");
    OfflineBackend::load(&env_dir("SOCRATES_MODELS"), 2).unwrap()
}

/// `labels.csv` rows: file, person, position hint "x~a-b" (fractions of the width), facing.
fn labels() -> Vec<(String, (f32, f32), bool)> {
    let dir = env_dir("SOCRATES_DATA").join("people");
    let text = std::fs::read_to_string(dir.join("labels.csv")).unwrap();
    let mut out = Vec::new();
    for line in text.lines().skip(1) {
        // The hint is the third field; colour fields may hold quoted commas, so split carefully.
        let mut fields = Vec::new();
        let mut cur = String::new();
        let mut quoted = false;
        for ch in line.chars() {
            match ch {
                '"' => quoted = !quoted,
                ',' if !quoted => fields.push(std::mem::take(&mut cur)),
                c => cur.push(c),
            }
        }
        fields.push(cur);
        let hint = &fields[2];
        let range = if let Some(r) = hint.strip_prefix("x~") {
            let (a, b) = r.split_once('-').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        } else {
            (0.0, 1.0)
        };
        out.push((fields[0].clone(), range, fields.last().unwrap().trim() == "yes"));
    }
    out
}

#[test]
fn every_labelled_person_is_detected_and_gaze_matches_facing_labels() {
    let b = backend();
    let dir = env_dir("SOCRATES_DATA").join("people");
    let labels = labels();
    let (mut detected, mut gaze_ok, mut misses) = (0, 0, Vec::new());
    let mut files: Vec<&str> = labels.iter().map(|l| l.0.as_str()).collect();
    files.dedup();
    for file in files {
        let img = image_io::decode_file_bytes(&std::fs::read(dir.join(file)).unwrap()).unwrap();
        let people = b.people(&img).unwrap();
        let w = img.width() as f32;
        let mut used = vec![false; people.len()];
        for (_, (a, bnd), facing) in labels.iter().filter(|l| l.0 == file) {
            // The detection whose centre lies in the hint range and is nearest its middle.
            let mid = (a + bnd) / 2.0;
            let best = people
                .iter()
                .enumerate()
                .filter(|(i, p)| {
                    let c = (p.detection.bbox.x1 + p.detection.bbox.x2) / 2.0 / w;
                    !used[*i] && c >= *a - 0.03 && c <= *bnd + 0.03
                })
                .min_by(|x, y| {
                    let cx = |p: &socrates_perception::offline::PersonView| {
                        ((p.detection.bbox.x1 + p.detection.bbox.x2) / 2.0 / w - mid).abs()
                    };
                    cx(x.1).total_cmp(&cx(y.1))
                });
            match best {
                Some((i, p)) => {
                    used[i] = true;
                    detected += 1;
                    let looking = OfflineBackend::gaze(p).is_some_and(|g| g.looking_at_robot);
                    if looking == *facing {
                        gaze_ok += 1;
                    } else {
                        misses.push(format!(
                            "{file} x~{a}-{bnd}: facing {facing}, gaze {:?}",
                            OfflineBackend::gaze(p).map(|g| g.yaw_deg)
                        ));
                    }
                }
                None => misses.push(format!("{file} x~{a}-{bnd}: NOT DETECTED")),
            }
        }
    }
    println!("detected {detected}/{}, gaze matches {gaze_ok}/{}; misses: {misses:#?}", labels.len(), labels.len());
    assert_eq!(detected, labels.len(), "{misses:#?}");
    assert!(gaze_ok >= labels.len() - 2, "gaze matched {gaze_ok}/{}: {misses:#?}", labels.len());
}

#[test]
fn appearance_on_the_dev_cases_beats_the_plain_baseline() {
    let b = backend();
    let cases = eval::read_cases(&env_dir("SOCRATES_DATA").join("appearance/dev/cases.csv")).unwrap();
    let r = eval::report(&eval::run_offline(&cases, &b, |_| {}));
    println!("{}", serde_json::to_string_pretty(&r).unwrap());
    // The labels were checked by eye and corrected (shared/data/README.md): 302 cases, 100 yes.
    assert_eq!(r.cases, 302);
    assert_eq!(r.failures, 0);
    // On the corrected labels today's model reaches 0.895 balanced accuracy / 0.912 precision
    // (0.880 before dark navy was named blue; the target, cross-validated on dev + dev2, is
    // 0.90 / 0.88: issue 23); this guards against regressions on the tuning set.
    assert!(r.balanced_accuracy >= 0.885, "balanced accuracy {:.3}", r.balanced_accuracy);
    assert!(r.precision >= 0.88, "precision {:.3}", r.precision);
}

#[test]
fn a_missing_model_file_is_named_at_start_up() {
    env_dir("ORT_DYLIB_PATH");
    let dir = tempfile::tempdir().unwrap();
    for f in ["yolox_nano.onnx", "face_detection_short_range.onnx"] {
        std::fs::copy(env_dir("SOCRATES_MODELS").join(f), dir.path().join(f)).unwrap();
    }
    let err = OfflineBackend::load(dir.path(), 1).unwrap_err();
    assert!(err.to_string().contains("face_landmark.onnx"), "{err}");
}

#[test]
fn a_pipelined_batch_answers_as_one_image_at_a_time_and_overlapping_runs_count_once() {
    env_dir("ORT_DYLIB_PATH");
    // As the service loads them: one one-thread session of each model per frame in flight.
    let b = OfflineBackend::load_pool(&env_dir("SOCRATES_MODELS"), 1, service::PIPELINE_DEPTH).unwrap();
    assert_eq!(b.models().sessions(), service::PIPELINE_DEPTH);
    let dir = env_dir("SOCRATES_DATA").join("people");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "jpg"))
        .collect();
    files.sort();
    assert!(files.len() >= 4, "the labelled photos");
    let inputs: Vec<PerceptionInput> = files
        .iter()
        .map(|f| {
            let data = std::fs::read(f).unwrap();
            let img = image_io::decode_file_bytes(&data).unwrap();
            let image = Image { encoding: ImageEncoding::Jpeg, width: img.width(), height: img.height(), data };
            PerceptionInput { image, sim_truth: None }
        })
        .collect();
    let detect = |inputs: Vec<PerceptionInput>| match service::handle(&b, &PerceptionRequest::Detect { inputs }) {
        PerceptionReply::Detect(r) => r,
        other => panic!("{other:?}"),
    };
    let one_by_one: Vec<_> = inputs.iter().map(|i| detect(vec![i.clone()]).remove(0)).collect();
    let models_before = b.models().ort_time();
    let (busy_before, started) = (onnx::ort_busy_time(), std::time::Instant::now());
    let batch = detect(inputs.clone());
    let (wall, busy) = (started.elapsed(), onnx::ort_busy_time() - busy_before);
    let summed = b.models().ort_time() - models_before;
    assert_eq!(batch, one_by_one, "same people, same order, batched or not");
    assert!(batch.iter().all(|r| r.as_ref().is_ok_and(|p| !p.is_empty())), "{batch:?}");
    // Busy time is the union of the runs' intervals: within the wall time, never more than the
    // runs' summed durations (more when they overlapped in two sessions).
    assert!(busy > std::time::Duration::ZERO && busy <= wall, "busy {busy:?} wall {wall:?}");
    assert!(busy <= summed + std::time::Duration::from_millis(1), "busy {busy:?} summed {summed:?}");
}
