//! With the `spot` feature: generates the Spot API (prost messages, tonic clients and servers)
//! from the descriptors embedded in the `bosdyn-api` wheel, through `fds.py`. No protoc, and no
//! proto or generated file in the repository. Without the feature it does nothing, and the build
//! needs no Python.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    #[cfg(feature = "spot")]
    if let Err(message) = spot::generate() {
        // Cargo shows this as the build error.
        eprintln!("{message}");
        std::process::exit(1);
    }
}

#[cfg(feature = "spot")]
mod spot {
    use std::path::PathBuf;
    use std::process::Command;

    use prost::Message;

    const WHEEL: &str = "bosdyn-api==5.2.0";

    pub fn generate() -> Result<(), String> {
        println!("cargo:rerun-if-changed=fds.py");
        println!("cargo:rerun-if-env-changed=SOCRATES_SPOT_PYTHON");
        let python = std::env::var("SOCRATES_SPOT_PYTHON").unwrap_or_else(|_| "python3".to_owned());
        let script = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").map_err(|e| e.to_string())?).join("fds.py");
        let help = format!(
            "the `spot` feature generates the Spot API from the `{WHEEL}` wheel (it brings Python `protobuf`).\n\
             Install it:   python3 -m pip install '{WHEEL}'\n\
             or point SOCRATES_SPOT_PYTHON at a Python that has it (`.ci/run` makes target/spot-venv).\n\
             Build without `--features spot` to leave the Spot backend out."
        );
        let output = Command::new(&python)
            .arg(&script)
            .output()
            .map_err(|e| format!("error: cannot run `{python}` ({e}).\n{help}"))?;
        let stderr = String::from_utf8_lossy(&output.stderr);
        if !output.status.success() {
            return Err(format!("error: `{python} fds.py` failed: {}\n{help}", stderr.trim()));
        }
        println!("cargo:warning=Spot API generated from {}", stderr.trim());
        let fds = prost_types::FileDescriptorSet::decode(output.stdout.as_slice())
            .map_err(|e| format!("error: `{python} fds.py` wrote no descriptor set ({e})"))?;
        tonic_prost_build::configure()
            .build_client(true)
            .build_server(true)
            .include_file("spot_api.rs")
            .compile_fds(fds)
            .map_err(|e| format!("error: generating the Spot API: {e}"))
    }
}
