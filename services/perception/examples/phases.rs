//! Developer tool: where the time of one frame goes (decode, detect, faces, measure), each
//! phase split into time inside ONNX Runtime and outside it.
//! `cargo run --release -p socrates-perception --example phases -- PHOTO...`
#![allow(clippy::unwrap_used, clippy::expect_used)]
use socrates_perception::{image_io, onnx, OfflineBackend};
use std::time::{Duration, Instant};
fn timed<T>(acc: &mut [Duration; 2], f: impl FnOnce() -> T) -> T {
    let (t, o) = (Instant::now(), onnx::ort_busy_time());
    let r = f();
    let ort = onnx::ort_busy_time() - o;
    acc[0] += t.elapsed() - ort;
    acc[1] += ort;
    r
}
fn main() {
    let b = OfflineBackend::load(&onnx::model_dir_from_env().unwrap(), 1).unwrap();
    let n = 10u32;
    let mut total = [[Duration::ZERO; 2]; 4];
    for path in std::env::args().skip(1) {
        let bytes = std::fs::read(&path).unwrap();
        let mut acc = [[Duration::ZERO; 2]; 4];
        let mut people = 0;
        for i in 0..=n {
            let mut a = [[Duration::ZERO; 2]; 4];
            let img = timed(&mut a[0], || image_io::decode_file_bytes(&bytes).unwrap());
            let dets = timed(&mut a[1], || b.models().detect_people(&img).unwrap());
            let found = timed(&mut a[2], || b.people(&img).unwrap());
            timed(&mut a[3], || {
                for p in &found {
                    std::hint::black_box(b.measure(&img, p));
                }
            });
            people = found.len();
            std::hint::black_box(dets);
            if i > 0 {
                for k in 0..4 {
                    acc[k][0] += a[k][0];
                    acc[k][1] += a[k][1];
                }
            }
        }
        // people() detects again: subtract the detector's share to get faces alone.
        let ms = |d: Duration| d.as_secs_f64() * 1000.0 / f64::from(n);
        let faces = [acc[2][0].saturating_sub(acc[1][0]), acc[2][1].saturating_sub(acc[1][1])];
        let rows = [("decode", acc[0]), ("detect", acc[1]), ("faces", faces), ("measure", acc[3])];
        let name = path.rsplit('/').next().unwrap_or(&path);
        let mut line = format!("{name:<36} {people} people");
        for (k, (label, v)) in rows.iter().enumerate() {
            line += &format!("  {label} {:.1}+{:.1}", ms(v[0]), ms(v[1]));
            total[k][0] += v[0];
            total[k][1] += v[1];
        }
        println!("{line}   (outside+inside ORT, ms)");
    }
    let f = std::env::args().count().saturating_sub(1).max(1) as f64;
    let ms = |d: Duration| d.as_secs_f64() * 1000.0 / f64::from(n) / f;
    let out: f64 =
        [0, 1, 3].iter().map(|&k| ms(total[k][0])).sum::<f64>() + ms(total[2][0].saturating_sub(total[1][0]));
    let ins: f64 = ms(total[1][1]) + ms(total[2][1]);
    println!("mean per frame: outside {out:.1} ms, inside {ins:.1} ms ({:.0}% outside)", 100.0 * out / (out + ins));
}
