//! THIRD-PARTY-NOTICES.md against what the repository ships: a row for every weight file in
//! weights/manifest.toml (with the manifest's licence named in it) and for every reference or
//! dataset-derived data file the repository tracks; every row's file exists; and the licence files
//! Cargo.toml's `MIT OR Apache-2.0` refers to are there.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The notices' table: file -> its row's cells after the file (what, from, licence).
fn notices() -> BTreeMap<String, Vec<String>> {
    let p = root().join("THIRD-PARTY-NOTICES.md");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    text.lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|l| {
            let (file, rest) = l.split_once("` |")?;
            let cells = rest
                .trim_end_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect();
            Some((file.to_string(), cells))
        })
        .collect()
}

/// Tracked files under a `tests/data` or `tests/golden` folder, and config/*.json, by walking the
/// tree (git may not be installed where the tests run).
fn data_files() -> Vec<String> {
    fn walk(dir: &Path, rel: &str, out: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if name.starts_with('.') || name == "target" {
                continue;
            }
            let rel = if rel.is_empty() {
                name.clone()
            } else {
                format!("{rel}/{name}")
            };
            if e.path().is_dir() {
                walk(&e.path(), &rel, out);
            } else if rel.contains("/tests/data/") || rel.contains("/tests/golden/") {
                out.push(rel);
            }
        }
    }
    let mut out = vec![];
    walk(&root().join("tasks"), "tasks", &mut out);
    for e in std::fs::read_dir(root().join("config")).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if name.ends_with(".json") {
            out.push(format!("config/{name}"));
        }
    }
    out.sort();
    out
}

#[test]
fn every_shipped_weight_and_data_file_has_a_notice_and_every_notice_a_file() {
    let rows = notices();
    let manifest = invigorate::boot::verify(&root().join("weights/manifest.toml"))
        .expect("the weights verify");
    assert!(!manifest.is_empty());
    let text = std::fs::read_to_string(root().join("weights/manifest.toml")).unwrap();
    let m: invigorate::boot::Manifest = toml::from_str(&text).unwrap();
    for w in &m.weights {
        let key = format!("weights/{}", w.file);
        let row = rows
            .get(&key)
            .unwrap_or_else(|| panic!("THIRD-PARTY-NOTICES.md has no row for {key}"));
        // Every licence the manifest names for it appears in its row.
        for licence in ["MIT", "Apache-2.0", "BSD", "PDDL"]
            .iter()
            .filter(|l| w.license.contains(*l))
        {
            assert!(
                row.last().is_some_and(|c| c.contains(licence)),
                "{key}: the manifest says {}, the notice {row:?}",
                w.license
            );
        }
    }
    let files = data_files();
    assert!(files.len() >= 8, "{files:?}");
    for f in &files {
        assert!(
            rows.contains_key(f),
            "THIRD-PARTY-NOTICES.md has no row for {f}"
        );
    }
    for (f, cells) in &rows {
        assert!(
            root().join(f).is_file(),
            "a notice for {f}, which is not there"
        );
        assert_eq!(cells.len(), 3, "{f}: what | from | licence, got {cells:?}");
    }
    for l in ["LICENSE-MIT", "LICENSE-APACHE"] {
        let text = std::fs::read_to_string(root().join(l)).unwrap_or_else(|e| panic!("{l}: {e}"));
        assert!(text.len() > 500, "{l} is not a licence text");
    }
    let apache = std::fs::read_to_string(root().join("LICENSE-APACHE")).unwrap();
    assert!(apache.contains("Version 2.0, January 2004"));
}
