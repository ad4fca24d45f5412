//! The README's scenario-key table is the parameter registry's: a test fails when someone
//! changes a declaration (a range, a default, a description) without regenerating it.

#[test]
fn the_readme_key_table_is_the_registry() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("README.md");
    let (begin, end) = ("<!-- params:begin -->\n", "<!-- params:end -->");
    let a = readme
        .find(begin)
        .expect("the README has the params:begin marker")
        + begin.len();
    let b = readme
        .find(end)
        .expect("the README has the params:end marker");
    let table = &readme[a..b];
    let want = sphlab::params::markdown();
    assert!(
        table == want,
        "README.md's key table is stale: replace the lines between the params markers with the \
         output of `cargo run -- params --markdown`.\n--- README ---\n{table}\n--- registry ---\n{want}"
    );
    // Every registered key is in it (a table that lost rows fails too).
    for p in sphlab::params::ALL {
        assert!(table.contains(&format!("`{}`", p.key)), "{} missing", p.key);
    }
}

/// The relative link targets of a Markdown text (`](target)`, anchors and web links left out).
fn relative_links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (k, _) in text.match_indices("](") {
        let rest = &text[k + 2..];
        let Some(end) = rest.find(')') else { continue };
        let target = rest[..end].split('#').next().unwrap_or("").trim();
        if !target.is_empty() && !target.contains("://") {
            out.push(target.to_string());
        }
    }
    out
}

#[test]
fn the_readme_is_short_and_reaches_every_study_document() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    let lines = readme.lines().count();
    assert!(
        lines <= 400,
        "README.md has {lines} lines; results go in benches/results/"
    );
    let results = root.join("benches/results");
    let index = std::fs::read_to_string(results.join("README.md")).expect("the results index");
    assert!(
        readme.contains("benches/results/README.md"),
        "the README links the index"
    );
    let mut studies = 0;
    for e in std::fs::read_dir(&results).expect("benches/results") {
        let path = e.expect("entry").path();
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("")
            .to_string();
        if !name.ends_with(".md") || name == "README.md" {
            continue;
        }
        studies += 1;
        assert!(
            readme.contains(&format!("benches/results/{name}"))
                || index.contains(&format!("({name}")),
            "benches/results/{name} is linked from neither README.md nor the results index"
        );
    }
    assert!(studies >= 10, "only {studies} study documents");
}

/// The results index lists each study once, in one table with its headline, command, commit
/// and machine (it gave its study table twice, and the second copy's SPHERIC headline had
/// gone stale).
#[test]
fn the_results_index_lists_each_study_once() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let index =
        std::fs::read_to_string(root.join("benches/results/README.md")).expect("the results index");
    let mut rows: std::collections::BTreeMap<String, usize> = Default::default();
    for line in index.lines().filter(|l| l.starts_with("| [")) {
        let target = relative_links(line)
            .into_iter()
            .next()
            .expect("a study link");
        *rows.entry(target).or_default() += 1;
        let cells = line.split(" | ").count();
        assert_eq!(
            cells, 5,
            "study, headline, command, commit, machine: {line}"
        );
    }
    assert!(rows.len() >= 10, "only {} studies listed", rows.len());
    for (study, n) in &rows {
        assert_eq!(*n, 1, "{study} is listed {n} times");
    }
}

#[test]
fn every_relative_link_of_the_documents_exists() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut docs = vec![
        root.join("README.md"),
        root.join("tests/README.md"),
        root.join("recordings/README.md"),
        root.join("benches/NOTES.md"),
    ];
    for e in std::fs::read_dir(root.join("benches/results")).expect("benches/results") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "md") {
            docs.push(p);
        }
    }
    let mut broken = Vec::new();
    for doc in &docs {
        let text = std::fs::read_to_string(doc).expect("a document");
        let dir = doc.parent().expect("a folder");
        for target in relative_links(&text) {
            if !dir.join(&target).exists() {
                broken.push(format!("{}: {target}", doc.display()));
            }
        }
    }
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}
