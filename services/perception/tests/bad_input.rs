//! Bad input never crashes perception: every case below gets a typed error in the reply, and
//! the next good request is still answered. Uses the simulator oracle (no models needed) except
//! where decoding is what is tested, which happens before any model runs.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use socrates_perception::service::{handle, MAX_BATCH};
use socrates_proto::{
    BoundingBox, Image, ImageEncoding, PerceptionErrorKind, PerceptionInput, PerceptionReply, PerceptionRequest,
    PersonAttributes, SimPersonInView,
};
use socrates_sim::SimOracle;

fn png(w: u32, h: u32) -> Vec<u8> {
    let img = image::RgbImage::from_pixel(w, h, image::Rgb([200, 200, 200]));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

fn sim_input() -> PerceptionInput {
    PerceptionInput {
        image: Image { encoding: ImageEncoding::Png, width: 64, height: 48, data: png(64, 48) },
        sim_truth: Some(vec![SimPersonInView {
            person_id: "dad".into(),
            bbox: BoundingBox { x1: 20.0, y1: 5.0, x2: 40.0, y2: 45.0 },
            distance_m: 2.0,
            bearing_rad: 0.0,
            visible_fraction: 1.0,
            facing_rad: 0.0,
            attributes: PersonAttributes {
                upper_colour: "white".into(),
                upper_garment: "shirt".into(),
                pattern: "plain".into(),
                hair_colour: "black".into(),
                hat: None,
            },
        }]),
    }
}

fn appearance(inputs: Vec<PerceptionInput>, text: &str, person: Option<BoundingBox>) -> PerceptionReply {
    handle(&SimOracle::default(), &PerceptionRequest::Appearance { inputs, person, appearance: text.into() })
}

fn first_error(reply: &PerceptionReply) -> PerceptionErrorKind {
    match reply {
        PerceptionReply::Appearance(v) => v[0].as_ref().unwrap_err().kind.clone(),
        PerceptionReply::Refused(e) => e.kind.clone(),
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn empty_and_huge_text_are_typed_errors() {
    assert_eq!(first_error(&appearance(vec![sim_input()], "", None)), PerceptionErrorKind::BadText);
    assert_eq!(first_error(&appearance(vec![sim_input()], &"blue ".repeat(2000), None)), PerceptionErrorKind::BadText);
    assert_eq!(first_error(&appearance(vec![sim_input()], "somebody nice", None)), PerceptionErrorKind::BadText);
}

#[test]
fn the_oracle_answers_sim_frames_and_refuses_real_ones() {
    let ok = appearance(vec![sim_input()], "wearing a white shirt with black hair", None);
    let PerceptionReply::Appearance(v) = ok else { panic!() };
    let a = v[0].as_ref().unwrap();
    assert!(a.matches, "{a:?}");
    let wrong = appearance(vec![sim_input()], "wearing a red shirt with black hair", None);
    let PerceptionReply::Appearance(v) = wrong else { panic!() };
    assert!(!v[0].as_ref().unwrap().matches);
    let mut real = sim_input();
    real.sim_truth = None;
    assert_eq!(
        first_error(&appearance(vec![real], "wearing a white shirt", None)),
        PerceptionErrorKind::UnsupportedFormat
    );
}

#[test]
fn oversize_batches_are_refused_whole() {
    let inputs = vec![sim_input(); MAX_BATCH + 1];
    assert_eq!(first_error(&appearance(inputs, "a white shirt", None)), PerceptionErrorKind::ImageSize);
}

#[test]
fn image_decoding_refuses_corrupt_truncated_empty_huge_and_unknown_images() {
    use socrates_perception::image_io::{decode, decode_file_bytes};
    let kind = |r: Result<image::RgbImage, socrates_proto::PerceptionError>| r.unwrap_err().kind;
    assert_eq!(kind(decode_file_bytes(b"")), PerceptionErrorKind::CorruptImage);
    assert_eq!(kind(decode_file_bytes(b"definitely not an image")), PerceptionErrorKind::UnsupportedFormat);
    let good = png(32, 32);
    assert_eq!(kind(decode_file_bytes(&good[..good.len() / 2])), PerceptionErrorKind::CorruptImage);
    // A PNG header that claims 30000 x 30000: refused from the header, before decoding.
    let mut huge = good.clone();
    huge[16..20].copy_from_slice(&30000u32.to_be_bytes());
    huge[20..24].copy_from_slice(&30000u32.to_be_bytes());
    let crc = crc32(&huge[12..29]);
    huge[29..33].copy_from_slice(&crc.to_be_bytes());
    assert_eq!(kind(decode_file_bytes(&huge)), PerceptionErrorKind::ImageSize);
    // GIF is a real format this service does not read.
    assert_eq!(kind(decode_file_bytes(b"GIF89a\x01\x00\x01\x00\x00\x00\x00;")), PerceptionErrorKind::UnsupportedFormat);
    let zero = Image { encoding: ImageEncoding::Rgb8, width: 0, height: 0, data: vec![] };
    assert_eq!(kind(decode(&zero)), PerceptionErrorKind::ImageSize);
    assert!(decode_file_bytes(&good).is_ok());
}

/// CRC-32 (IEEE) as PNG chunks use it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

#[test]
fn a_box_outside_the_image_is_a_typed_error() {
    use socrates_perception::image_io::clip_box;
    let outside = BoundingBox { x1: 500.0, y1: 500.0, x2: 600.0, y2: 600.0 };
    assert_eq!(clip_box(&outside, 64, 48).unwrap_err().kind, PerceptionErrorKind::BoxOutsideImage);
    let partly = BoundingBox { x1: -10.0, y1: 0.0, x2: 30.0, y2: 100.0 };
    assert_eq!(clip_box(&partly, 64, 48).unwrap(), BoundingBox { x1: 0.0, y1: 0.0, x2: 30.0, y2: 48.0 });
}

#[test]
fn the_oracle_misses_more_people_far_away_and_is_deterministic() {
    let oracle = SimOracle::default();
    let mut p = sim_input().sim_truth.unwrap().remove(0);
    let near = oracle.detection_probability(&p, std::f64::consts::FRAC_PI_4);
    p.distance_m = 7.5;
    let far = oracle.detection_probability(&p, std::f64::consts::FRAC_PI_4);
    p.bearing_rad = 0.7;
    let far_edge = oracle.detection_probability(&p, std::f64::consts::FRAC_PI_4);
    assert!(near == 1.0 && far < 0.4 && far_edge < far, "{near} {far} {far_edge}");
    // The exact oracle (the compose fault suite's) misses only what is hidden.
    let exact = SimOracle { noise: socrates_sim::OracleNoise::exact() };
    assert_eq!(exact.detection_probability(&p, std::f64::consts::FRAC_PI_4), 1.0);
    p.visible_fraction = 0.5;
    assert_eq!(exact.detection_probability(&p, std::f64::consts::FRAC_PI_4), 0.5);
    let a = handle(&oracle, &PerceptionRequest::Detect { inputs: vec![sim_input()] });
    let b = handle(&oracle, &PerceptionRequest::Detect { inputs: vec![sim_input()] });
    assert_eq!(a, b);
}

#[test]
fn the_oracle_reads_a_navy_garment_as_the_description_means_it() {
    // The description's words are read with the text model's colours ("navy" means blue): a
    // navy-shirted person must match "navy" (a generated building found every navy target
    // unmatchable: the truth "navy" was compared with the text's "blue").
    let mut input = sim_input();
    input.sim_truth.as_mut().unwrap()[0].attributes.upper_colour = "navy".into();
    let exact = SimOracle { noise: socrates_sim::OracleNoise::exact() };
    let ask = |text: &str| {
        let r = handle(
            &exact,
            &PerceptionRequest::Appearance { inputs: vec![input.clone()], person: None, appearance: text.into() },
        );
        let PerceptionReply::Appearance(v) = r else { panic!("{r:?}") };
        v[0].as_ref().unwrap().matches
    };
    assert!(ask("wearing a navy sweater with black hair"));
    assert!(ask("wearing a blue shirt with black hair"));
    assert!(!ask("wearing a red shirt with black hair"));
    assert!(!ask("wearing a navy shirt with blonde hair"));
}
