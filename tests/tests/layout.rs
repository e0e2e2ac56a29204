//! The workspace's layout keeps its shape: no two source files of a crate import each
//! other. A file's imports are its `use` lines and the `crate::…` / `super::…` paths
//! in its code (tests excluded), each resolved to the file of the longest module
//! path it names (a re-export counts where it is written).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Module path (within its crate) of every `.rs` file under `src`.
fn modules(src: &Path) -> BTreeMap<Vec<String>, PathBuf> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let rel = p.strip_prefix(src).unwrap().with_extension("");
                let mut parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if matches!(
                    parts.last().map(String::as_str),
                    Some("lib" | "main" | "mod")
                ) {
                    parts.pop();
                }
                out.insert(parts, p);
            }
        }
    }
    out
}

/// The paths `text` names: `crate::a::b`, `super::a` (made absolute from `me`), and
/// the first segments of relative `use a::b` lines (children of `me`).
fn named_paths(text: &str, me: &[String]) -> Vec<Vec<String>> {
    let code: String = text
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    // An inline test module ends the product code; `#[cfg(test)] mod tests;` (a
    // file of its own) does not.
    let code = code.split("#[cfg(test)]\nmod tests {").next().unwrap_or("");
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == ':';
    let mut out = Vec::new();
    for (prefix, base) in [
        ("crate::", Vec::new()),
        ("super::", me[..me.len().saturating_sub(1)].to_vec()),
    ] {
        let mut rest = code;
        while let Some(i) = rest.find(prefix) {
            let before = rest[..i].chars().next_back();
            let tail = &rest[i + prefix.len()..];
            let end = tail.find(|c: char| !ident(c)).unwrap_or(tail.len());
            if !before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
                let mut p = base.clone();
                p.extend(
                    tail[..end]
                        .split("::")
                        .filter(|s| !s.is_empty())
                        .map(String::from),
                );
                out.push(p);
            }
            rest = &tail[end..];
        }
    }
    for line in code.lines() {
        let l = line.trim_start();
        let l = l
            .strip_prefix("pub(crate) ")
            .or_else(|| l.strip_prefix("pub "))
            .unwrap_or(l);
        if let Some(u) = l.strip_prefix("use ") {
            let first = u.split("::").next().unwrap_or("");
            if u.contains("::")
                && !["crate", "super", "self", "std", "core", "alloc"].contains(&first)
                && first.chars().all(|c| c.is_ascii_lowercase() || c == '_')
            {
                let mut p = me.to_vec();
                p.push(first.to_string());
                out.push(p);
            }
        }
    }
    out
}

#[test]
fn no_two_files_of_a_crate_import_each_other() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut circles = Vec::new();
    let mut files = 0;
    for e in std::fs::read_dir(&root).unwrap() {
        let src = e.unwrap().path().join("src");
        if !src.is_dir() || src.starts_with(root.join("target")) {
            continue;
        }
        let mods = modules(&src);
        files += mods.len();
        let mut deps: BTreeMap<&PathBuf, BTreeSet<&PathBuf>> = BTreeMap::new();
        for (me, file) in &mods {
            let text = std::fs::read_to_string(file).unwrap();
            for p in named_paths(&text, me) {
                let hit = (1..=p.len()).rev().find_map(|n| mods.get(&p[..n]));
                if let Some(f) = hit.filter(|f| *f != file) {
                    deps.entry(file).or_default().insert(f);
                }
            }
        }
        for (a, ds) in &deps {
            for b in ds {
                if a < b && deps.get(b).is_some_and(|d| d.contains(a)) {
                    circles.push(format!("{} <-> {}", a.display(), b.display()));
                }
            }
        }
    }
    assert!(
        files > 150,
        "only {files} source files found under {}",
        root.display()
    );
    assert!(
        circles.is_empty(),
        "files that import each other:\n{}",
        circles.join("\n")
    );
}
