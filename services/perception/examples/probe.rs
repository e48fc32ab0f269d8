//! Developer probe: run the offline appearance evaluation and write per-case results.
#![allow(clippy::unwrap_used, clippy::expect_used)]
use socrates_perception::{eval, offline::OfflineBackend, onnx};
fn main() {
    let cases = eval::read_cases(std::path::Path::new(&std::env::args().nth(1).unwrap())).unwrap();
    let backend = OfflineBackend::load(&onnx::model_dir_from_env().unwrap(), 2).unwrap();
    let results = eval::run_offline(&cases, &backend, |_| {});
    let r = eval::report(&results);
    println!("{}", serde_json::to_string_pretty(&r).unwrap());
    let mut w = String::from("image,expected,predicted,score,attr,appearance,evidence,error\n");
    for c in &results {
        w += &format!(
            "{},{},{},{:.3},{},\"{}\",\"{}\",{}\n",
            c.image,
            c.expected,
            c.predicted,
            c.score,
            c.error_attribute.clone().unwrap_or_default(),
            c.appearance,
            c.evidence,
            c.error.clone().unwrap_or_default()
        );
    }
    std::fs::write("/tmp/o/cases.csv", w).unwrap();
    let mut f = String::from("image,hair_l,hair_c,hair_h,hair_n,gap,contrast,stripes,torso_l,torso_c,torso_h,brim\n");
    let mut seen = std::collections::HashSet::new();
    for c in &cases {
        if !seen.insert(c.image.clone()) {
            continue;
        }
        let img = socrates_perception::image_io::decode_file_bytes(&std::fs::read(&c.image).unwrap()).unwrap();
        let Some(p) = backend.main_person(&img, None).unwrap() else { continue };
        let m = backend.measure(&img, &p);
        let h = m.hair.median.unwrap_or(socrates_perception::colour::Lch { l: -1.0, c: -1.0, h: -1.0 });
        let t = m.torso.median.unwrap_or(socrates_perception::colour::Lch { l: -1.0, c: -1.0, h: -1.0 });
        f += &format!(
            "{},{:.1},{:.1},{:.0},{},{:.2},{:.1},{:.2},{:.1},{:.1},{:.0},{:.2}\n",
            c.image.file_name().unwrap().to_string_lossy(),
            h.l,
            h.c,
            h.h,
            m.hair.pixels,
            m.head_top_gap.unwrap_or(-1.0),
            m.crown_contrast.unwrap_or(-1.0),
            m.stripes,
            t.l,
            t.c,
            t.h,
            m.brim_span.unwrap_or(-1.0)
        );
    }
    std::fs::write("/tmp/o/features.csv", f).unwrap();
}
// (features dump below)
