//! Where the KDMRL solve spends its time (release build): `cargo run --release -p
//! socrates-approach --example kdmrl_profile`.
use std::time::Instant;

use socrates_approach::bench::all_samples;
use socrates_approach::kdmrl::{density, KroneckerKernel};
use socrates_approach::{DemoSet, KdmrlParams, StateGrid};

fn main() {
    let path = std::env::args().nth(1).unwrap_or_else(|| "data/approach/demonstrations.json".into());
    let set = match DemoSet::load(std::path::Path::new(&path)) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let grid = StateGrid::paper();
    let p = KdmrlParams::default();
    let samples = all_samples(&set, &grid, p.delta);
    let time = |label: &str, f: &mut dyn FnMut()| {
        let mut v: Vec<f64> = (0..50)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        v.sort_by(f64::total_cmp);
        println!("{label}: {:.3} ms", v[25]);
    };
    let kernel = KroneckerKernel::new(&grid, p.sigma_reward);
    time("eigendecompositions", &mut || {
        std::hint::black_box(KroneckerKernel::new(&grid, p.sigma_reward));
    });
    time("density K_D g", &mut || {
        std::hint::black_box(density(&grid, &samples, p.sigma_density, p.z));
    });
    let b = density(&grid, &samples, p.sigma_density, p.z);
    time("spectral pair", &mut || {
        std::hint::black_box(kernel.apply_spectral_pair(&b, |m| m, |m| m * m));
    });
}
