//! Developer tool: where the time of one frame goes (decode, detect, faces, measure).
//! `cargo run --release -p socrates-perception --example phases -- PHOTO...`
#![allow(clippy::unwrap_used, clippy::expect_used)]
use socrates_perception::{image_io, onnx, OfflineBackend};
use std::time::Instant;
fn main() {
    let b = OfflineBackend::load(&onnx::model_dir_from_env().unwrap(), 2).unwrap();
    for path in std::env::args().skip(1) {
        let bytes = std::fs::read(&path).unwrap();
        for _ in 0..2 {
            let t = Instant::now();
            let img = image_io::decode_file_bytes(&bytes).unwrap();
            let t_dec = t.elapsed();
            let t = Instant::now();
            let dets = b.models().detect_people(&img).unwrap();
            let t_det = t.elapsed();
            let t = Instant::now();
            let people = b.people(&img).unwrap();
            let t_people = t.elapsed();
            let t = Instant::now();
            for p in &people {
                std::hint::black_box(b.measure(&img, p));
            }
            let t_meas = t.elapsed();
            println!("{path}: decode {t_dec:?} detect {t_det:?} people(detect+faces) {t_people:?} measure {t_meas:?} ({} dets)", dets.len());
        }
    }
}
