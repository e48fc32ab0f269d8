//! The crate layering of docs/architecture.md, read from `cargo metadata`:
//! - libraries (`proto`, `crates/*`) depend on no service and not on the simulator;
//! - no service (`services/*` but the `socrates` binary) depends on another service or on the
//!   simulator (`sim/`), directly or through a library; tests and benchmarks may (dev-dependencies);
//! - the search in particular links no simulator, renderer or perception service, and ONNX
//!   Runtime only through `socrates-vision` (the embeddings its prior needs);
//! - the crate graph in docs/architecture.md is the manifests' own.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use serde_json::Value;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layer {
    Library,
    Service,
    Simulator,
    /// The `socrates` binary and the cross-service tests: they put everything together.
    Assembly,
}

impl Layer {
    fn word(self) -> &'static str {
        match self {
            Layer::Library => "library",
            Layer::Service => "service",
            Layer::Simulator => "simulation",
            Layer::Assembly => "assembly",
        }
    }
}

#[derive(Debug)]
struct Crate {
    layer: Layer,
    /// The crate's folder, relative to the workspace root.
    dir: String,
    /// Workspace crates this one needs to build (normal and build dependencies).
    needs: BTreeSet<String>,
    /// Every dependency name, external ones included (normal and build).
    external: BTreeSet<String>,
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").canonicalize().unwrap()
}

fn layer_of(manifest: &Path, root: &Path) -> Layer {
    let rel = manifest.strip_prefix(root).unwrap();
    let top = rel.components().next().unwrap().as_os_str().to_string_lossy().into_owned();
    match top.as_str() {
        "proto" | "crates" => Layer::Library,
        "sim" => Layer::Simulator,
        "services" if rel.starts_with("services/socrates") => Layer::Assembly,
        "services" => Layer::Service,
        _ => Layer::Assembly,
    }
}

fn workspace() -> BTreeMap<String, Crate> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = root();
    let out = std::process::Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(&root)
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr));
    let meta: Value = serde_json::from_slice(&out.stdout).unwrap();
    let packages = meta["packages"].as_array().unwrap();
    let names: BTreeSet<String> = packages.iter().map(|p| p["name"].as_str().unwrap().to_owned()).collect();
    packages
        .iter()
        .map(|p| {
            let manifest = PathBuf::from(p["manifest_path"].as_str().unwrap());
            let deps: Vec<(String, bool)> = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].as_str() != Some("dev"))
                .map(|d| {
                    let name = d["name"].as_str().unwrap().to_owned();
                    let local = names.contains(&name);
                    (name, local)
                })
                .collect();
            let dir = manifest.parent().unwrap().strip_prefix(&root).unwrap().to_string_lossy().into_owned();
            let krate = Crate {
                layer: layer_of(&manifest, &root),
                dir,
                needs: deps.iter().filter(|(_, l)| *l).map(|(n, _)| n.clone()).collect(),
                external: deps.iter().map(|(n, _)| n.clone()).collect(),
            };
            (p["name"].as_str().unwrap().to_owned(), krate)
        })
        .collect()
}

/// Every workspace crate `name` needs to build, itself excluded.
fn closure(ws: &BTreeMap<String, Crate>, name: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo: Vec<&str> = ws[name].needs.iter().map(String::as_str).collect();
    while let Some(n) = todo.pop() {
        if seen.insert(n.to_owned()) {
            todo.extend(ws[n].needs.iter().map(String::as_str));
        }
    }
    seen
}

#[test]
fn the_workspace_has_the_documented_layers() {
    let ws = workspace();
    let of = |layer: Layer| -> BTreeSet<&str> {
        ws.iter().filter(|(_, c)| c.layer == layer).map(|(n, _)| n.as_str()).collect()
    };
    assert_eq!(
        of(Layer::Library),
        BTreeSet::from([
            "socrates-demos",
            "socrates-llm",
            "socrates-map",
            "socrates-nav",
            "socrates-proto",
            "socrates-ros2",
            "socrates-runtime",
            "socrates-spot",
            "socrates-vision"
        ])
    );
    assert_eq!(
        of(Layer::Service),
        BTreeSet::from([
            "socrates-approach",
            "socrates-console",
            "socrates-perception",
            "socrates-robot",
            "socrates-ros2-bridge",
            "socrates-search"
        ])
    );
    assert_eq!(of(Layer::Simulator), BTreeSet::from(["socrates-sim"]));
}

#[test]
fn no_service_or_library_depends_on_a_service_or_the_simulator() {
    let ws = workspace();
    let mut wrong = Vec::new();
    for (name, c) in &ws {
        if !matches!(c.layer, Layer::Library | Layer::Service) {
            continue;
        }
        for dep in closure(&ws, name) {
            let other = ws[&dep].layer;
            if matches!(other, Layer::Service | Layer::Simulator | Layer::Assembly) {
                wrong.push(format!("{name} ({:?}) needs {dep} ({other:?})", c.layer));
            }
        }
    }
    assert!(wrong.is_empty(), "layering broken:\n{}", wrong.join("\n"));
}

#[test]
fn the_search_links_onnx_runtime_only_through_the_vision_library() {
    let ws = workspace();
    let needs = closure(&ws, "socrates-search");
    assert!(needs.contains("socrates-vision"), "{needs:?}");
    for name in ["socrates-sim", "socrates-robot", "socrates-perception"] {
        assert!(!needs.contains(name), "the search needs {name}");
    }
    let mut built: Vec<String> = needs.into_iter().collect();
    built.push("socrates-search".into());
    let with_ort: Vec<&str> =
        built.iter().filter(|n| ws[n.as_str()].external.contains("ort")).map(String::as_str).collect();
    assert_eq!(with_ort, vec!["socrates-vision"], "crates of the search's build that name ort");
}

/// The crate-graph table as the manifests say it should read.
fn crate_table(ws: &BTreeMap<String, Crate>) -> Vec<String> {
    let mut rows: Vec<(&Crate, &String)> = ws.iter().map(|(n, c)| (c, n)).collect();
    rows.sort_by_key(|(c, n)| (c.layer as u8, (*n).clone()));
    rows.iter()
        .map(|(c, n)| {
            let needs: Vec<String> = c.needs.iter().map(|d| format!("`{d}`")).collect();
            let needs = if needs.is_empty() { "—".to_owned() } else { needs.join(", ") };
            format!("| `{n}` | `{}` | {} | {needs} |", c.dir, c.layer.word())
        })
        .collect()
}

#[test]
fn the_crate_graph_in_the_architecture_doc_is_the_manifests_own() {
    let ws = workspace();
    let doc = std::fs::read_to_string(root().join("docs/architecture.md")).unwrap();
    let (_, rest) = doc.split_once("<!-- crate-graph -->").expect("the crate-graph marker");
    let (table, _) = rest.split_once("<!-- /crate-graph -->").expect("the end marker");
    let documented: Vec<String> =
        table.lines().map(str::trim).filter(|l| l.starts_with("| `")).map(str::to_owned).collect();
    let expected = crate_table(&ws);
    assert!(
        documented == expected,
        "docs/architecture.md's crate graph differs from the manifests; it should read:\n{}",
        expected.join("\n")
    );
}
