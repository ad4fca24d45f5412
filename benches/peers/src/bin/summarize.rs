//! Print a markdown table of the peer benchmarks' medians from Criterion's output.
//!
//! `cargo run -p sphlab-peers --profile perf --bin summarize [-- CRITERION_DIR]`
//!
//! CRITERION_DIR defaults to `$CRITERION_HOME`, else `$CARGO_TARGET_DIR/criterion`, else
//! `target/criterion` (where `cargo bench` writes). Every `new/benchmark.json` below it with
//! its `new/estimates.json` is one row: the latest run of that case.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::{env, fs, process};

/// The sphlab case each group's ratios refer to, by benchmark kind.
fn reference(group: &str) -> &'static str {
    if group.starts_with("knn/") {
        "sphlab_knn_nearest"
    } else {
        "sphlab_rcut"
    }
}

/// Display order of the libraries within a case.
const ORDER: [&str; 10] = [
    "sphlab_rcut",
    "sphlab_rcut_cf0.5",
    "sphlab_knn_nearest",
    "sphlab_knn_nearest_cf1.26",
    "sphlab_knn_union",
    "splashsurf_par",
    "splashsurf_flat",
    "kiddo_within",
    "kiddo_within_unsorted",
    "kiddo_nearest_n",
];

struct Row {
    group: String,
    library: String,
    threads: String,
    /// Median and its 95% confidence interval, in ns.
    median: f64,
    lo: f64,
    hi: f64,
}

fn find(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n == "new") && p.join("benchmark.json").is_file() {
                out.push(p);
            } else {
                find(&p, out);
            }
        }
    }
}

fn read_json(p: &Path) -> Option<Value> {
    serde_json::from_str(&fs::read_to_string(p).ok()?).ok()
}

fn row(new_dir: &Path) -> Option<Row> {
    let b = read_json(&new_dir.join("benchmark.json"))?;
    let e = read_json(&new_dir.join("estimates.json"))?;
    let s = |v: &Value| v.as_str().map(str::to_owned);
    let m = &e["median"];
    Some(Row {
        group: s(&b["group_id"])?,
        library: s(&b["function_id"]).unwrap_or_default(),
        threads: s(&b["value_str"]).unwrap_or_default(),
        median: m["point_estimate"].as_f64()?,
        lo: m["confidence_interval"]["lower_bound"].as_f64()?,
        hi: m["confidence_interval"]["upper_bound"].as_f64()?,
    })
}

/// Sort key of a group id `kind/size/param`: size, then kind, then param.
fn group_key(g: &str) -> (u64, String, String) {
    let mut it = g.split('/');
    let kind = it.next().unwrap_or("").to_owned();
    let size = it.next().unwrap_or("");
    let param = it.collect::<Vec<_>>().join("/");
    let n = if let Some(m) = size.strip_suffix('M') {
        m.parse::<u64>().map(|v| v * 1_000_000)
    } else if let Some(k) = size.strip_suffix('k') {
        k.parse::<u64>().map(|v| v * 1000)
    } else {
        size.parse::<u64>()
    };
    (n.unwrap_or(u64::MAX), kind, param)
}

fn main() {
    let dir = env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .or_else(|| env::var_os("CRITERION_HOME").map(PathBuf::from))
        .or_else(|| env::var_os("CARGO_TARGET_DIR").map(|t| PathBuf::from(t).join("criterion")))
        .unwrap_or_else(|| PathBuf::from("target/criterion"));
    let mut dirs = Vec::new();
    find(&dir, &mut dirs);
    let mut rows: Vec<Row> = dirs.iter().filter_map(|d| row(d)).collect();
    // Only this crate's cases (the same directory may hold other Criterion benchmarks).
    rows.retain(|r| r.group.starts_with("fixed_radius/") || r.group.starts_with("knn/"));
    if rows.is_empty() {
        eprintln!(
            "no peer benchmark results under {} (run `cargo bench -p sphlab-peers --profile \
             perf` first, or pass Criterion's directory)",
            dir.display()
        );
        process::exit(1);
    }
    let lib_rank = |l: &str| ORDER.iter().position(|o| *o == l).unwrap_or(ORDER.len());
    let threads = |t: &str| t.trim_end_matches('t').parse::<u32>().unwrap_or(u32::MAX);
    rows.sort_by(|a, b| {
        (
            group_key(&a.group),
            threads(&a.threads),
            lib_rank(&a.library),
        )
            .cmp(&(
                group_key(&b.group),
                threads(&b.threads),
                lib_rank(&b.library),
            ))
    });

    println!("Criterion medians from `{}`.", dir.display());
    println!(
        "Ratio = median / median of the sphlab reference at the same thread count \
         (`sphlab_rcut` for fixed radius, `sphlab_knn_nearest` for kNN); > 1 is slower than sphlab."
    );
    println!();
    println!("| case | library | threads | median (ms) | 95% CI (ms) | ratio to sphlab |");
    println!("|---|---|---:|---:|---:|---:|");
    for r in &rows {
        let reference = rows
            .iter()
            .find(|q| {
                q.group == r.group && q.threads == r.threads && q.library == reference(&r.group)
            })
            .map(|q| q.median);
        let ratio = reference.map_or_else(|| "–".to_owned(), |m| format!("{:.2}", r.median / m));
        println!(
            "| {} | {} | {} | {:.1} | {:.1}–{:.1} | {} |",
            r.group,
            r.library,
            r.threads.trim_end_matches('t'),
            r.median / 1e6,
            r.lo / 1e6,
            r.hi / 1e6,
            ratio
        );
    }
}
