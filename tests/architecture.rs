//! The source tree keeps the shape the README describes: modules grouped by pipeline stage, no
//! import cycle between files, no stage reaching up into a later one, no file over 800 lines and no
//! function over 120 lines unless a `// Long because:` comment above it says why.
//!
//! Dependencies are read from the code (not comments) before a file's `#[cfg(test)]` module:
//! every `crate::a::b` path, `use crate::a::{b, c::d}` group and `super::` path.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Longest source file allowed (lines, unit tests included).
const MAX_FILE_LINES: usize = 800;
/// Longest function allowed without a written reason (lines).
const MAX_FN_LINES: usize = 120;

/// Rank of each top-level module, bottom to top: a module may use its own wing and lower ranks
/// only (wings of one rank, such as the plywood and the printing paths, not each other).
const RANKS: &[(&str, u32)] = &[
    ("error", 0),
    ("util", 1),
    ("catalog", 2),
    ("profiles", 3),
    ("mesh", 4),
    ("physics", 5),
    ("design", 6),
    ("print", 6),
    ("layout", 7),
    ("output", 8),
    ("machine", 8),
    ("verify", 9),
    ("make", 9),
    ("explore", 9),
    // The local web page's server, over every stage.
    ("ui", 10),
    // The binary's flags, used by main.rs only; the library never sees them.
    ("cli", 11),
];

/// Every library source file as (module path like `design::slice`, file path).
fn modules() -> BTreeMap<String, PathBuf> {
    fn walk(dir: &Path, src: &Path, out: &mut BTreeMap<String, PathBuf>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, src, out);
            } else if p.extension().is_some_and(|e| e == "rs") {
                let rel = p.strip_prefix(src).unwrap().with_extension("");
                let mut segs: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if segs.last().is_some_and(|s| s == "mod") {
                    segs.pop();
                }
                let name = segs.join("::");
                if name != "lib" && name != "main" {
                    out.insert(name, p);
                }
            }
        }
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut out = BTreeMap::new();
    walk(&src, &src, &mut out);
    out
}

/// The file's code before its unit tests (`#[cfg(test)]` then a `mod tests` line), with comment
/// lines blanked.
fn code_of(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let end = (0..lines.len())
        .find(|&i| {
            lines[i].trim() == "#[cfg(test)]"
                && lines
                    .get(i + 1)
                    .is_some_and(|n| n.trim_end().ends_with("mod tests {"))
        })
        .unwrap_or(lines.len());
    lines[..end]
        .iter()
        .map(|l| {
            if l.trim_start().starts_with("//") {
                ""
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The module-looking paths (`a::b::c`, lowercase segments) that follow `crate::` in `code`,
/// expanding `{...}` groups.
fn crate_paths(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().last();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(is_ident) {
            continue;
        }
        group_paths("", rest, &mut out);
    }
    out
}

/// Paths of the use-tree starting at `text`, each prefixed with `prefix`.
fn group_paths(prefix: &str, text: &str, out: &mut Vec<String>) {
    let mut path = prefix.to_string();
    let mut t = text;
    loop {
        let n = t.find(|c: char| !is_ident(c)).unwrap_or(t.len());
        let seg = &t[..n];
        if seg.is_empty() {
            if let Some(inner) = t.strip_prefix('{') {
                // Split the group at its top-level commas.
                let (mut depth, mut start) = (0, 0);
                for (k, c) in inner.char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' if depth == 0 => {
                            group_paths(&path, inner[start..k].trim(), out);
                            return;
                        }
                        '}' => depth -= 1,
                        ',' if depth == 0 => {
                            group_paths(&path, inner[start..k].trim(), out);
                            start = k + 1;
                        }
                        _ => {}
                    }
                }
            }
            break;
        }
        if seg == "self" || seg.starts_with(|c: char| c.is_ascii_uppercase()) {
            break;
        }
        if !path.is_empty() {
            path.push_str("::");
        }
        path.push_str(seg);
        t = &t[n..];
        match t.strip_prefix("::") {
            Some(r) => t = r,
            None => break,
        }
    }
    if !path.is_empty() {
        out.push(path);
    }
}

/// The longest prefix of `path` that is a module.
fn resolve(path: &str, mods: &BTreeMap<String, PathBuf>) -> Option<String> {
    let segs: Vec<&str> = path.split("::").collect();
    (1..=segs.len())
        .rev()
        .map(|n| segs[..n].join("::"))
        .find(|m| mods.contains_key(m))
}

/// File-level dependencies: module -> modules it uses.
fn graph(mods: &BTreeMap<String, PathBuf>) -> BTreeMap<String, BTreeSet<String>> {
    let mut g = BTreeMap::new();
    for (m, p) in mods {
        let code = code_of(&std::fs::read_to_string(p).unwrap());
        let mut deps = BTreeSet::new();
        for path in crate_paths(&code) {
            if let Some(r) = resolve(&path, mods).filter(|r| r != m) {
                deps.insert(r);
            }
        }
        if code.contains("super::") {
            let parent = m.rsplit_once("::").map(|(a, _)| a.to_string());
            if let Some(parent) = parent.filter(|p| mods.contains_key(p)) {
                deps.insert(parent);
            }
        }
        g.insert(m.clone(), deps);
    }
    g
}

/// A cycle through `start`, if the graph has one (depth-first search).
fn find_cycle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn dfs(
        v: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(v.to_string(), 1);
        stack.push(v.to_string());
        for w in &g[v] {
            match state.get(w.as_str()).copied().unwrap_or(0) {
                1 => {
                    let i = stack.iter().position(|s| s == w).unwrap();
                    let mut c = stack[i..].to_vec();
                    c.push(w.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = dfs(w, g, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(v.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for v in g.keys() {
        if !state.contains_key(v.as_str())
            && let Some(c) = dfs(v, g, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

fn wing(m: &str) -> &str {
    m.split("::").next().unwrap()
}

fn rank(m: &str) -> u32 {
    let w = wing(m);
    RANKS
        .iter()
        .find(|(n, _)| *n == w)
        .unwrap_or_else(|| panic!("module {m}: add its wing to RANKS in tests/architecture.rs"))
        .1
}

#[test]
fn no_import_cycle_between_files() {
    let mods = modules();
    let g = graph(&mods);
    assert!(
        g.get("output").is_some_and(|d| d.contains("layout::job")),
        "the dependency reader finds nothing: {g:?}"
    );
    if let Some(c) = find_cycle(&g) {
        panic!("import cycle: {}", c.join(" -> "));
    }
}

#[test]
fn no_stage_uses_a_later_stage() {
    let mods = modules();
    let mut bad = Vec::new();
    for (m, deps) in graph(&mods) {
        for d in deps {
            if wing(&d) != wing(&m) && rank(&d) >= rank(&m) {
                bad.push(format!("{m} uses {d}"));
            }
        }
    }
    assert!(bad.is_empty(), "stages reaching up or sideways: {bad:#?}");
}

#[test]
fn files_and_functions_stay_short() {
    let mut bad = Vec::new();
    let mut files: Vec<PathBuf> = modules().into_values().collect();
    files.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/main.rs"));
    files.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs"));
    for p in files {
        let text = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        if lines.len() > MAX_FILE_LINES {
            bad.push(format!("{}: {} lines", p.display(), lines.len()));
        }
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim_start();
            let indent = &l[..l.len() - t.len()];
            let is_fn = ["fn ", "pub fn ", "pub(crate) fn ", "pub(super) fn "]
                .iter()
                .any(|k| t.starts_with(k));
            if !is_fn || l.trim_end().ends_with(';') {
                continue;
            }
            let Some(end) = (i + 1..lines.len()).find(|&j| lines[j] == format!("{indent}}}"))
            else {
                continue;
            };
            let len = end - i + 1;
            let reason = lines[..i]
                .iter()
                .rev()
                .take_while(|a| {
                    let a = a.trim_start();
                    a.starts_with("//") || a.starts_with("#[")
                })
                .any(|a| a.contains("Long because:"));
            if len > MAX_FN_LINES && !reason {
                bad.push(format!("{}:{}: {} lines: {}", p.display(), i + 1, len, t));
            }
        }
    }
    assert!(bad.is_empty(), "too long (split, or say why): {bad:#?}");
}

#[test]
fn the_reader_sees_groups_and_nested_paths() {
    let mut v = Vec::new();
    group_paths("", "a::{b, c::{d, E}, self, F}", &mut v);
    assert_eq!(v, ["a::b", "a::c::d", "a::c", "a", "a"]);
    assert_eq!(
        crate_paths("use crate::x::Y;\nlet z = crate::p::q::r(1); notcrate::w"),
        ["x", "p::q::r"]
    );
}
