//! The architecture as a rule: the solver core (`neighbors`, `sph`, `solver`, `scenario`,
//! `driver`, `params`) knows nothing of Rerun or egui; loggers and the panel observe it from
//! outside. This test reads the core's sources and fails on any use of either.

use std::path::{Path, PathBuf};

const CORE: [&str; 6] = [
    "src/neighbors",
    "src/sph",
    "src/solver",
    "src/scenario",
    "src/driver.rs",
    "src/params.rs",
];

fn sources(p: &Path, out: &mut Vec<PathBuf>) {
    if p.is_dir() {
        for e in std::fs::read_dir(p).expect("readable source folder") {
            sources(&e.expect("entry").path(), out);
        }
    } else if p.extension().is_some_and(|e| e == "rs") {
        out.push(p.to_path_buf());
    }
}

#[test]
fn the_core_imports_neither_rerun_nor_egui() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for c in CORE {
        sources(&root.join(c), &mut files);
    }
    assert!(files.len() >= 20, "found only {} core files", files.len());
    let mut offences = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).expect("readable source");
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
        "the solver core uses the viewer side:\n{}",
        offences.join("\n")
    );
}
