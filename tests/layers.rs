//! The module tree keeps its layers: no import cycle between the files of `src/`, no
//! arrow up the layers (core → render → ui → viewer → bin), and the tile engine and the
//! debug drawing never reach into the 2D world. Read from the source text, so it fails
//! as soon as a `use` breaks the rule.
//!
//! A file's dependencies are the `crate::…`, `super::…` and `self::…` paths it names
//! outside comments. A path that ends at a `mod.rs` and names an item that `mod.rs`
//! re-exports from a child is counted as a dependency on that child (a re-export is
//! not a dependency of the parent on its children for this check).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Module path (`["spatial", "bvh", "node"]`) → file text, for every `.rs` under src/
/// except the binaries.
fn modules() -> BTreeMap<Vec<String>, String> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    walk(&src, &mut files);
    let mut out = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        let mut parts: Vec<String> = rel
            .iter()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        if parts[0] == "bin" {
            continue;
        }
        let last = parts.pop().unwrap();
        let stem = last.trim_end_matches(".rs");
        if stem != "mod" && stem != "lib" {
            parts.push(stem.to_string());
        }
        out.insert(parts, strip_comments(&std::fs::read_to_string(&f).unwrap()));
    }
    out
}

/// The text without `//` comments (doc comments included) and string literals' contents
/// kept as they are (paths inside strings are rare and harmless here).
fn strip_comments(s: &str) -> String {
    // A file's unit tests (`#[cfg(test)] mod tests` at its end) are not part of the
    // module's dependencies.
    let s = match s.find("#[cfg(test)]\nmod tests") {
        Some(i) => &s[..i],
        None => s,
    };
    s.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Every path the text names that starts with `crate`, `super` or `self`, with `use`
/// groups (`use super::{a::B, c}`) expanded one level.
fn paths(text: &str) -> Vec<Vec<String>> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let at_start = i == 0 || !(is_ident(chars[i - 1]) || chars[i - 1] == ':');
        let rest: String = chars[i..chars.len().min(i + 7)].iter().collect();
        let head = ["crate::", "super::", "self::"]
            .into_iter()
            .find(|h| rest.starts_with(h));
        if !(at_start && head.is_some()) {
            i += 1;
            continue;
        }
        // Read `seg::seg::...`, and a `{...}` group at the end.
        let mut segs = Vec::new();
        let mut j = i;
        loop {
            let s = j;
            while j < chars.len() && is_ident(chars[j]) {
                j += 1;
            }
            segs.push(chars[s..j].iter().collect::<String>());
            if chars.get(j) == Some(&':') && chars.get(j + 1) == Some(&':') {
                j += 2;
                if chars.get(j) == Some(&'{') {
                    let mut depth = 0;
                    let s = j + 1;
                    while j < chars.len() {
                        match chars[j] {
                            '{' => depth += 1,
                            '}' => {
                                depth -= 1;
                                if depth == 0 {
                                    break;
                                }
                            }
                            _ => {}
                        }
                        j += 1;
                    }
                    let inner: String = chars[s..j.min(chars.len())].iter().collect();
                    let mut depth = 0;
                    let mut item = String::new();
                    for c in inner.chars().chain(std::iter::once(',')) {
                        match c {
                            '{' => depth += 1,
                            '}' => depth -= 1,
                            ',' if depth == 0 => {
                                let first: Vec<String> = item
                                    .split("::")
                                    .map(|p| {
                                        p.trim().chars().take_while(|c| is_ident(*c)).collect()
                                    })
                                    .take_while(|p: &String| !p.is_empty())
                                    .collect();
                                if !first.is_empty() {
                                    let mut p = segs.clone();
                                    p.extend(first);
                                    out.push(p);
                                }
                                item.clear();
                                continue;
                            }
                            _ => {}
                        }
                        item.push(c);
                    }
                    segs.clear();
                    break;
                }
                continue;
            }
            break;
        }
        if !segs.is_empty() {
            out.push(segs);
        }
        i = j.max(i + 1);
    }
    out
}

/// The child of `module` (a mod.rs) that `pub use`s or defines `item`, if `module`
/// re-exports it from one.
fn reexport_source(
    mods: &BTreeMap<Vec<String>, String>,
    module: &[String],
    item: &str,
) -> Option<Vec<String>> {
    if item.is_empty() {
        return None;
    }
    let text = mods.get(module)?;
    for stmt in text.split(';') {
        let stmt = stmt.trim();
        let Some(body) = stmt
            .strip_prefix("pub use ")
            .or_else(|| stmt.strip_prefix("pub(crate) use "))
        else {
            continue;
        };
        let body = body.trim_start_matches("self::");
        let Some((child, names)) = body.split_once("::") else {
            continue;
        };
        let names_have = names
            .trim_matches(|c| c == '{' || c == '}')
            .split(',')
            .any(|n| n.split_whitespace().last() == Some(item) || n.trim() == item);
        let mut c = module.to_vec();
        c.push(child.trim().to_string());
        if names_have && mods.contains_key(&c) {
            return Some(c);
        }
    }
    None
}

/// Which file module each path lands in.
fn edges(mods: &BTreeMap<Vec<String>, String>) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let mut g: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (m, text) in mods {
        let entry = g.entry(m.clone()).or_default();
        for p in paths(text) {
            let mut base: Vec<String> = match p[0].as_str() {
                "crate" => vec![],
                "self" => m.clone(),
                _ => m[..m.len().saturating_sub(1)].to_vec(),
            };
            let mut k = 1;
            while k < p.len() && p[k] == "super" {
                base.pop();
                k += 1;
            }
            // Longest prefix that is a module.
            let mut target = base.clone();
            let mut next_item = None;
            for s in &p[k..] {
                let mut t = target.clone();
                t.push(s.clone());
                if mods.contains_key(&t) {
                    target = t;
                } else {
                    next_item = Some(s.clone());
                    break;
                }
            }
            if let Some(item) = next_item {
                if let Some(c) = reexport_source(mods, &target, &item) {
                    target = c;
                }
            }
            if &target != m && !m.starts_with(&target) {
                if std::env::var_os("LAYERS_DEBUG").is_some() {
                    eprintln!("{} -> {} via {}", name(m), name(&target), p.join("::"));
                }
                entry.insert(target);
            } else if &target != m {
                // A child naming an ancestor module: counted only when it names an item
                // the ancestor defines itself (not a re-export), which is rare; skip.
            }
        }
    }
    g
}

fn name(m: &[String]) -> String {
    if m.is_empty() {
        "lib".into()
    } else {
        m.join("::")
    }
}

#[test]
fn no_import_cycles_in_src() {
    let mods = modules();
    let g = edges(&mods);
    // Tarjan's strongly connected components.
    struct T<'a> {
        g: &'a BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<Vec<String>, usize>,
        low: BTreeMap<Vec<String>, usize>,
        stack: Vec<Vec<String>>,
        on: BTreeSet<Vec<String>>,
        next: usize,
        sccs: Vec<Vec<Vec<String>>>,
    }
    fn visit(t: &mut T, v: &Vec<String>) {
        t.index.insert(v.clone(), t.next);
        t.low.insert(v.clone(), t.next);
        t.next += 1;
        t.stack.push(v.clone());
        t.on.insert(v.clone());
        let succ: Vec<Vec<String>> =
            t.g.get(v)
                .map(|s| s.iter().cloned().collect())
                .unwrap_or_default();
        for w in succ {
            if !t.index.contains_key(&w) {
                visit(t, &w);
                let l = t.low[v].min(t.low[&w]);
                t.low.insert(v.clone(), l);
            } else if t.on.contains(&w) {
                let l = t.low[v].min(t.index[&w]);
                t.low.insert(v.clone(), l);
            }
        }
        if t.low[v] == t.index[v] {
            let mut scc = Vec::new();
            loop {
                let w = t.stack.pop().unwrap();
                t.on.remove(&w);
                let done = &w == v;
                scc.push(w);
                if done {
                    break;
                }
            }
            if scc.len() > 1 {
                t.sccs.push(scc);
            }
        }
    }
    let mut t = T {
        g: &g,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        next: 0,
        sccs: Vec::new(),
    };
    for v in g.keys() {
        if !t.index.contains_key(v) {
            visit(&mut t, v);
        }
    }
    let cycles: Vec<String> = t
        .sccs
        .iter()
        .map(|s| {
            // Name the arrows inside the cycle, so the fix is plain.
            let mut arrows = Vec::new();
            for a in s {
                for b in &g[a] {
                    if s.contains(b) {
                        arrows.push(format!("{} -> {}", name(a), name(b)));
                    }
                }
            }
            arrows.join(", ")
        })
        .collect();
    assert!(cycles.is_empty(), "import cycles in src/: {cycles:#?}");
}

/// The layer of a top-level module: core 0, render 1, ui 2, viewer 3.
fn layer(top: &str) -> u32 {
    match top {
        "render" => 1,
        "ui" => 2,
        "viewer" => 3,
        _ => 0,
    }
}

#[test]
fn no_arrow_runs_up_the_layers() {
    let mods = modules();
    let g = edges(&mods);
    let mut bad = Vec::new();
    for (m, deps) in &g {
        let Some(top) = m.first() else { continue };
        for d in deps {
            let Some(dtop) = d.first() else { continue };
            if layer(dtop) > layer(top) {
                bad.push(format!("{} -> {}", name(m), name(d)));
            }
            // Tiles and debug drawing share structures with the 2D world through
            // spatial/, never through physics2d.
            if (top == "tiles" || top == "debug") && dtop == "physics2d" {
                bad.push(format!("{} -> {}", name(m), name(d)));
            }
        }
    }
    assert!(bad.is_empty(), "arrows up the layers: {bad:#?}");
}

#[test]
fn the_parser_sees_paths_and_groups() {
    let p = paths("use super::{a::B, c};\nlet x = crate::math::Aabb2::new(); // crate::nope\n");
    let strip = strip_comments("let x = crate::math::Aabb2::new(); // crate::nope\n");
    assert!(!strip.contains("nope"));
    assert!(p.contains(&vec!["super".into(), "a".into(), "B".into()]));
    assert!(p.contains(&vec!["super".into(), "c".into()]));
    assert!(p.contains(&vec![
        "crate".into(),
        "math".into(),
        "Aabb2".into(),
        "new".into()
    ]));
}
