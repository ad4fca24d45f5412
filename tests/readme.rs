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
