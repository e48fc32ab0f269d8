//! Developer tool: time `measure` alone on the people of some photos (`DUMP=1` prints every
//! measurement instead, to compare two versions of the code bit for bit).
//! `cargo run --release -p socrates-perception --example measure_loop -- PHOTO...`
#![allow(clippy::unwrap_used, clippy::expect_used)]
use socrates_perception::{image_io, onnx, OfflineBackend};
fn main() {
    let b = OfflineBackend::load(&onnx::model_dir_from_env().unwrap(), 2).unwrap();
    let mut all = Vec::new();
    for path in std::env::args().skip(1) {
        let img = image_io::decode_file_bytes(&std::fs::read(&path).unwrap()).unwrap();
        let people = b.people(&img).unwrap();
        all.push((path, img, people));
    }
    if std::env::var_os("DUMP").is_some() {
        for (path, img, people) in &all {
            for p in people {
                println!("{path} {p:?} {:?}", b.measure(img, p));
            }
        }
        return;
    }
    let t = std::time::Instant::now();
    for _ in 0..20 {
        for (_, img, people) in &all {
            for p in people {
                std::hint::black_box(b.measure(img, p));
            }
        }
    }
    let n: usize = all.iter().map(|a| a.2.len()).sum();
    println!("{n} people, {:?} per person", t.elapsed() / (20 * n as u32));
}
