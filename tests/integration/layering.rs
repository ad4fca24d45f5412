//! The architecture as a rule. The engine (`src/engine`, crate `sphlab_engine`) is kept apart
//! from the front ends by the compiler: it does not depend on rerun, egui or the `sphlab`
//! crate. Inside each crate, the modules form layers, and a module may use only modules of
//! the layers below its own. This test reads the sources and fails on any use of a module of
//! the same or a higher layer, so no two modules import each other and `ui` never reaches
//! into `bench`. It also keeps rerun and egui out of the scenario layer.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The engine's layers, lowest first.
const ENGINE: &[&[&str]] = &[
    &["par", "param", "simd"],
    &["neighbors"],
    &["sph"],
    &["solver"],
    &["driver", "analysis", "gas"],
    &["params"],
];

/// The `sphlab` crate's layers above the engine, lowest first (the engine's modules, which
/// the crate re-exports, are below all of them).
const FRONT: &[&[&str]] = &[
    &["exit", "scenario"],
    &["report", "signals"],
    &["logging", "vtk"],
    &["bench", "ui"],
    &["cli"],
];

fn layer_of<'a>(layers: &[&[&'a str]]) -> BTreeMap<&'a str, usize> {
    let mut m = BTreeMap::new();
    for (k, names) in layers.iter().enumerate() {
        for n in names.iter() {
            m.insert(*n, k + 1);
        }
    }
    m
}

fn sources(p: &Path, out: &mut Vec<PathBuf>) {
    if p.is_dir() {
        for e in std::fs::read_dir(p).expect("readable source folder") {
            sources(&e.expect("entry").path(), out);
        }
    } else if p.extension().is_some_and(|e| e == "rs") {
        out.push(p.to_path_buf());
    }
}

/// The top-level module a file of a crate rooted at `root` belongs to (`None` for the crate
/// root itself and for `main.rs`).
fn module_of(root: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(root).ok()?;
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    let name = first.strip_suffix(".rs").unwrap_or(&first).to_string();
    (!["lib", "main"].contains(&name.as_str())).then_some(name)
}

/// Every top-level module named through `crate::` in a source text (comments left out), with
/// its line number.
fn crate_uses(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        for (k, _) in code.match_indices("crate::") {
            if code[..k]
                .chars()
                .last()
                .is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$')
            {
                continue; // `$crate::` in a macro, or part of a longer name
            }
            let rest = &code[k + "crate::".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.push((n + 1, name));
            }
        }
        // `use crate::{a, b}`: the names inside the braces.
        if let Some(k) = code.find("crate::{") {
            let inner = &code[k + "crate::{".len()..];
            for part in inner.split([',', '}']) {
                let name: String = part
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    out.push((n + 1, name));
                }
            }
        }
    }
    out
}

/// The uses in `files` (of a crate rooted at `root`) that break the layering: a module using
/// one of its own layer or above. Names not in `layers` (items of the crate root, the
/// engine's modules re-exported by the front-end crate) count as below every layer.
fn offences(root: &Path, files: &[(PathBuf, String)], layers: &[&[&str]]) -> Vec<String> {
    let layer = layer_of(layers);
    let mut out = Vec::new();
    for (file, text) in files {
        let Some(module) = module_of(root, file) else {
            continue;
        };
        let own = *layer
            .get(module.as_str())
            .unwrap_or_else(|| panic!("{}: module `{module}` is in no layer", file.display()));
        for (line, used) in crate_uses(text) {
            if used == module {
                continue;
            }
            if let Some(&k) = layer.get(used.as_str())
                && k >= own
            {
                out.push(format!(
                    "{}:{line}: `{module}` (layer {own}) uses `{used}` (layer {k})",
                    file.display()
                ));
            }
        }
    }
    out
}

fn read(root: &Path, skip: Option<&Path>) -> Vec<(PathBuf, String)> {
    let mut files = Vec::new();
    sources(root, &mut files);
    files
        .into_iter()
        .filter(|f| skip.is_none_or(|s| !f.starts_with(s)))
        .map(|f| {
            let t = std::fs::read_to_string(&f).expect("readable source");
            (f, t)
        })
        .collect()
}

#[test]
fn every_module_uses_only_the_layers_below_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let engine_root = src.join("engine");
    let engine = read(&engine_root, None);
    let front = read(&src, Some(&engine_root));
    assert!(
        engine.len() >= 30,
        "found only {} engine files",
        engine.len()
    );
    assert!(
        front.len() >= 40,
        "found only {} front-end files",
        front.len()
    );
    let mut bad = offences(&engine_root, &engine, ENGINE);
    bad.extend(offences(&src, &front, FRONT));
    assert!(
        bad.is_empty(),
        "modules use modules of their own layer or above (see src/lib.rs and \
         src/engine/lib.rs for the layers):\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_check_finds_an_upward_use() {
    let root = Path::new("/x");
    let files = vec![
        (
            root.join("scenario/mod.rs"),
            "use crate::cli::bad_input; // up\nuse crate::solver::Solver;\n".to_string(),
        ),
        (
            root.join("ui/panel.rs"),
            "use crate::{bench::calibrate, logging};\n".to_string(),
        ),
        (
            root.join("bench/mod.rs"),
            "// crate::cli in a comment\nuse crate::logging;\n".to_string(),
        ),
    ];
    let bad = offences(root, &files, FRONT);
    assert_eq!(bad.len(), 2, "{bad:#?}");
    assert!(bad[0].contains("`scenario` (layer 1) uses `cli`"));
    assert!(bad[1].contains("`ui` (layer 4) uses `bench`"));
}

#[test]
fn the_scenario_layer_imports_neither_rerun_nor_egui() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut offences = Vec::new();
    for (f, text) in read(&src.join("scenario"), None) {
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for name in ["rerun", "egui", "eframe", "crate::logging", "crate::ui"] {
                let hit = code.match_indices(name).any(|(k, _)| {
                    // A path use (`rerun::`, `use egui`), not a word inside another name.
                    let before = code[..k].chars().last();
                    let after = code[k + name.len()..].chars().next();
                    !before.is_some_and(|c| c.is_alphanumeric() || c == '_')
                        && !after.is_some_and(|c| c.is_alphanumeric() || c == '_')
                });
                if hit {
                    offences.push(format!("{}:{}: {}", f.display(), n + 1, line.trim()));
                }
            }
        }
    }
    assert!(
        offences.is_empty(),
        "the scenario layer uses the viewer side:\n{}",
        offences.join("\n")
    );
}

#[test]
fn the_engine_crate_depends_on_no_front_end() {
    // The compiler enforces the engine's separation only as far as its manifest allows.
    let manifest = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("src/engine/Cargo.toml"),
    )
    .expect("src/engine/Cargo.toml");
    let deps = manifest
        .split("[dependencies]")
        .nth(1)
        .expect("a [dependencies] table");
    for name in [
        "rerun", "egui", "eframe", "sphlab =", "sphlab ", "clap", "plotters",
    ] {
        assert!(
            !deps.lines().any(|l| l.trim_start().starts_with(name)),
            "the engine depends on `{name}`"
        );
    }
}
