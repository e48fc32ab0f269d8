//! The CLIP-style backend with a tiny ONNX model pair that the test generates
//! (`services/perception/clip/make_tiny_clip.py`, needs the Python `onnx` package; `.ci/run`
//! installs it): real loading, tokenising, embedding, contrast scoring and relevance map.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use socrates_perception::clip::ClipBackend;
use socrates_perception::PerceptionBackend;
use socrates_proto::{BoundingBox, Image, ImageEncoding, PerceptionErrorKind, PerceptionInput};

fn tiny_model() -> tempfile::TempDir {
    assert!(std::env::var_os("ORT_DYLIB_PATH").is_some(), "ORT_DYLIB_PATH is not set: run the tests through .ci/run");
    let dir = tempfile::tempdir().unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/clip/make_tiny_clip.py");
    let out = std::process::Command::new("python3").arg(script).arg(dir.path()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    dir
}

/// A photo: left half white, right half red.
fn photo() -> PerceptionInput {
    let img =
        image::RgbImage::from_fn(
            64,
            64,
            |x, _| if x < 32 { image::Rgb([250, 250, 250]) } else { image::Rgb([220, 20, 20]) },
        );
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).unwrap();
    PerceptionInput { image: Image { encoding: ImageEncoding::Png, width: 64, height: 64, data: png }, sim_truth: None }
}

#[test]
fn zero_shot_colour_questions_and_the_relevance_box() {
    let dir = tiny_model();
    let clip = ClipBackend::load(dir.path(), None, 1).unwrap();
    let white_half = BoundingBox { x1: 0.0, y1: 0.0, x2: 32.0, y2: 64.0 };
    let red_half = BoundingBox { x1: 32.0, y1: 0.0, x2: 64.0, y2: 64.0 };
    let yes = clip.appearance(&photo(), Some(&white_half), "wearing a white shirt").unwrap();
    assert!(yes.matches && yes.score > 0.8, "{yes:?}");
    let no = clip.appearance(&photo(), Some(&white_half), "wearing a red shirt").unwrap();
    assert!(!no.matches, "{no:?}");
    assert!(clip.appearance(&photo(), Some(&red_half), "wearing a red shirt").unwrap().matches);
    // On the whole photo the patches that agree with "white" are the left ones.
    let whole = clip.appearance(&photo(), None, "wearing a white shirt").unwrap();
    let b = whole.bbox.unwrap();
    assert!(b.x2 <= 33.0 && b.x1 < 1.0, "relevance box {b:?}");
    let caption = clip.caption(&photo(), Some(&red_half), Some("lab")).unwrap();
    assert_eq!(caption, "a person in a red top, in the lab");
}

#[test]
fn missing_files_bad_text_and_no_detector_are_typed_errors() {
    let dir = tiny_model();
    std::fs::remove_file(dir.path().join("tokenizer.json")).unwrap();
    let err = ClipBackend::load(dir.path(), None, 1).unwrap_err();
    assert!(err.to_string().contains("tokenizer.json"), "{err}");
    let dir = tiny_model();
    let clip = ClipBackend::load(dir.path(), None, 1).unwrap();
    assert_eq!(clip.appearance(&photo(), None, " ").unwrap_err().kind, PerceptionErrorKind::BadText);
    assert!(clip.detect(&photo()).unwrap_err().message.contains("offline models"));
}
