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

/// The sibling modules a module of a folder names (`super::name`, `crate::path::name`, or a
/// name inside `super::{…}`), comments left out. `prefix` is the folder's path from the crate
/// root (`sph` for `src/engine/sph`, `ui::worker` for `src/ui/worker`).
fn sibling_uses(text: &str, prefix: &str, siblings: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        let mut names: Vec<&str> = Vec::new();
        for pat in ["super::".to_string(), format!("crate::{prefix}::")] {
            for (k, _) in code.match_indices(pat.as_str()) {
                let rest = &code[k + pat.len()..];
                if let Some(inner) = rest.strip_prefix('{') {
                    names.extend(inner.split([',', '}']).map(|p| p.trim()));
                } else {
                    names.push(rest);
                }
            }
        }
        for n in names {
            let name: String = n
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if siblings.contains(&name) && !out.contains(&name) {
                out.push(name);
            }
        }
    }
    out
}

/// The modules of one folder (files other than `mod.rs`, and sub-folders with a `mod.rs`)
/// and, for each, the siblings it names.
fn folder_graph(dir: &Path, prefix: &str) -> BTreeMap<String, Vec<String>> {
    let mut modules: BTreeMap<String, PathBuf> = BTreeMap::new();
    for e in std::fs::read_dir(dir).expect("readable folder") {
        let p = e.expect("entry").path();
        let name = p
            .file_stem()
            .and_then(|n| n.to_str())
            .unwrap_or("")
            .to_string();
        let is_module = (p.is_dir() && p.join("mod.rs").exists())
            || (p.extension().is_some_and(|e| e == "rs")
                && !["mod", "lib", "main"].contains(&name.as_str()));
        if is_module {
            modules.insert(name, p);
        }
    }
    let names: Vec<String> = modules.keys().cloned().collect();
    modules
        .iter()
        .map(|(m, p)| {
            let mut files = Vec::new();
            sources(p, &mut files);
            let mut uses = Vec::new();
            for f in files {
                let text = std::fs::read_to_string(&f).expect("readable source");
                // A module's tests (at its end) may use any sibling, e.g. the O(n²)
                // reference search.
                let code = text.split("#[cfg(test)]").next().unwrap_or("");
                for u in sibling_uses(code, prefix, &names) {
                    if u != *m && !uses.contains(&u) {
                        uses.push(u);
                    }
                }
            }
            (m.clone(), uses)
        })
        .collect()
}

/// A circle of imports in `graph`, if there is one (depth-first search).
fn circle(graph: &BTreeMap<String, Vec<String>>) -> Option<Vec<String>> {
    fn visit(
        m: &str,
        graph: &BTreeMap<String, Vec<String>>,
        path: &mut Vec<String>,
        done: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        if let Some(k) = path.iter().position(|p| p == m) {
            let mut c = path[k..].to_vec();
            c.push(m.to_string());
            return Some(c);
        }
        if done.iter().any(|d| d == m) {
            return None;
        }
        path.push(m.to_string());
        for n in graph.get(m).into_iter().flatten() {
            if let Some(c) = visit(n, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.push(m.to_string());
        None
    }
    let mut done = Vec::new();
    graph
        .keys()
        .find_map(|m| visit(m, graph, &mut Vec::new(), &mut done))
}

/// Inside every folder of `src`, the modules import each other one way only: no circle of
/// `super::` (or `crate::folder::`) uses among siblings outside their tests, so each folder
/// has a layering of its own (`sph/pair.rs`, the pair vocabulary, imports no pass; `scenario/validate.rs`
/// builds on `keys.rs`, never the reverse).
#[test]
fn no_folder_holds_a_circle_of_imports() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut folders = Vec::new();
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        out.push(dir.to_path_buf());
        for e in std::fs::read_dir(dir).expect("readable folder") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                walk(&p, out);
            }
        }
    }
    walk(&src, &mut folders);
    let mut circles = Vec::new();
    for dir in &folders {
        // The path from the crate root: the engine is a crate of its own.
        let rel = dir
            .strip_prefix(src.join("engine"))
            .or_else(|_| dir.strip_prefix(&src))
            .expect("inside src");
        let prefix: Vec<&str> = rel.iter().filter_map(|c| c.to_str()).collect();
        if prefix.is_empty() {
            continue; // the crate roots: `offences` layers their modules
        }
        if let Some(c) = circle(&folder_graph(dir, &prefix.join("::"))) {
            circles.push(format!("{}: {}", dir.display(), c.join(" → ")));
        }
    }
    assert!(folders.len() >= 10, "found only {} folders", folders.len());
    assert!(
        circles.is_empty(),
        "circles of imports:\n{}",
        circles.join("\n")
    );
}

#[test]
fn the_folder_check_finds_a_circle() {
    let siblings = vec![
        "keys".to_string(),
        "validate".to_string(),
        "load".to_string(),
    ];
    assert_eq!(
        sibling_uses(
            "use super::{keys, load::from_str};\n// super::validate\n",
            "scenario",
            &siblings
        ),
        vec!["keys", "load"]
    );
    assert_eq!(
        sibling_uses(
            "let x = crate::scenario::validate::with(s);",
            "scenario",
            &siblings
        ),
        vec!["validate"]
    );
    let mut g = BTreeMap::new();
    g.insert("keys".to_string(), vec!["validate".to_string()]);
    g.insert("validate".to_string(), vec!["load".to_string()]);
    g.insert("load".to_string(), vec![]);
    assert_eq!(circle(&g), None);
    g.insert("load".to_string(), vec!["keys".to_string()]);
    assert_eq!(
        circle(&g),
        Some(vec![
            "keys".into(),
            "validate".into(),
            "load".into(),
            "keys".into()
        ])
    );
}
