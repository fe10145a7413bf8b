//! No import circle between the files of a crate (core, exporters, and the binary): each file's
//! `crate::` and `super::` paths are resolved to the module files they name, and the graph of
//! files must have no cycle. A circle means two modules own parts of one concept (issue 12).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Module path (`wing::fit`) of every .rs file under src.
fn modules(src: &Path) -> BTreeMap<String, PathBuf> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let rel = p.strip_prefix(src).unwrap().with_extension("");
                let mut parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if parts.last().is_some_and(|l| l == "mod" || l == "lib") {
                    parts.pop();
                }
                out.insert(parts.join("::"), p);
            }
        }
    }
    out
}

/// The text of a file without its `#[cfg(test)]` module (tests may reach anywhere).
fn without_tests(text: &str) -> &str {
    text.find("#[cfg(test)]\nmod tests")
        .map_or(text, |i| &text[..i])
}

/// Paths of the form `crate::a::b` or `super::a` in `text`, with `use` groups expanded one level.
fn references(module: &str, text: &str) -> Vec<Vec<String>> {
    let mut refs = Vec::new();
    let parent: Vec<String> = {
        let mut p: Vec<String> = module
            .split("::")
            .filter(|s| !s.is_empty())
            .map(str::to_owned)
            .collect();
        p.pop();
        p
    };
    let bytes = text.as_bytes();
    for (start, kw) in text
        .match_indices("crate::")
        .map(|(i, _)| (i, "crate::"))
        .chain(text.match_indices("super::").map(|(i, _)| (i, "super::")))
    {
        if start > 0 && (bytes[start - 1].is_ascii_alphanumeric() || bytes[start - 1] == b'_') {
            continue;
        }
        let rest = &text[start + kw.len()..];
        let end = rest
            .find(|c: char| {
                !(c.is_alphanumeric()
                    || c == '_'
                    || c == ':'
                    || c == '{'
                    || c == '}'
                    || c == ','
                    || c == ' '
                    || c == '\n')
            })
            .unwrap_or(rest.len());
        let path = &rest[..end];
        let base: Vec<String> = if kw == "super::" {
            parent.clone()
        } else {
            Vec::new()
        };
        // `a::b::{c, d::e}`: the prefix, and each member below it.
        let (head, group) = match path.find('{') {
            Some(i) => (&path[..i], Some(&path[i + 1..])),
            None => (path, None),
        };
        let head: Vec<String> = head
            .split("::")
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(str::to_owned)
            .collect();
        let mut full = base.clone();
        full.extend(head.iter().cloned());
        refs.push(full.clone());
        if let Some(g) = group {
            let g = &g[..g.find('}').unwrap_or(g.len())];
            for m in g.split(',') {
                let mut f = full.clone();
                f.extend(
                    m.split("::")
                        .map(str::trim)
                        .filter(|s| !s.is_empty())
                        .map(str::to_owned),
                );
                refs.push(f);
            }
        }
    }
    refs
}

#[test]
fn the_files_of_each_crate_import_each_other_in_no_circle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for src in ["src", "../exporters/src", "../src"] {
        let circles = circles(&root.join(src));
        assert!(
            circles.is_empty(),
            "import circles in {src}:\n{}",
            circles.join("\n")
        );
    }
    // The check sees a circle where there is one.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.rs"), "use crate::b::B;\npub struct A;\n").unwrap();
    std::fs::write(dir.path().join("b.rs"), "use crate::a::A;\npub struct B;\n").unwrap();
    assert_eq!(circles(dir.path()), ["a <-> b"]);
}

/// The import circles between the files under `src`, each as `a <-> b`.
fn circles(src: &Path) -> Vec<String> {
    let mods = modules(src);
    let mut edges: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for (m, path) in &mods {
        let text = std::fs::read_to_string(path).unwrap();
        for r in references(m, without_tests(&text)) {
            // The longest prefix of the path that is a module file.
            let target = (1..=r.len())
                .rev()
                .map(|k| r[..k].join("::"))
                .find(|k| mods.contains_key(k));
            if let Some(t) = target
                && t != *m
                && !t.is_empty()
                && !m.starts_with(&format!("{t}::"))
            {
                let t = mods.get_key_value(&t).unwrap().0.as_str();
                edges.entry(m.as_str()).or_default().insert(t);
            }
        }
    }
    // Tarjan's strongly connected components: any with more than one file is a circle.
    let names: Vec<&str> = mods.keys().map(String::as_str).collect();
    let index_of: BTreeMap<&str, usize> = names.iter().enumerate().map(|(i, n)| (*n, i)).collect();
    let adj: Vec<Vec<usize>> = names
        .iter()
        .map(|n| {
            edges
                .get(n)
                .map_or(vec![], |s| s.iter().map(|t| index_of[t]).collect())
        })
        .collect();
    sccs(&adj)
        .into_iter()
        .filter(|c| c.len() > 1)
        .map(|c| {
            let mut c: Vec<&str> = c.iter().map(|&i| names[i]).collect();
            c.sort();
            c.join(" <-> ")
        })
        .collect()
}

fn sccs(adj: &[Vec<usize>]) -> Vec<Vec<usize>> {
    struct S<'a> {
        adj: &'a [Vec<usize>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        out: Vec<Vec<usize>>,
    }
    fn visit(s: &mut S, v: usize) {
        s.index[v] = Some(s.next);
        s.low[v] = s.next;
        s.next += 1;
        s.stack.push(v);
        s.on[v] = true;
        for &w in &s.adj[v] {
            match s.index[w] {
                None => {
                    visit(s, w);
                    s.low[v] = s.low[v].min(s.low[w]);
                }
                Some(i) if s.on[w] => s.low[v] = s.low[v].min(i),
                _ => {}
            }
        }
        if Some(s.low[v]) == s.index[v] {
            let mut c = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on[w] = false;
                c.push(w);
                if w == v {
                    break;
                }
            }
            s.out.push(c);
        }
    }
    let n = adj.len();
    let mut s = S {
        adj,
        index: vec![None; n],
        low: vec![0; n],
        on: vec![false; n],
        stack: vec![],
        next: 0,
        out: vec![],
    };
    for v in 0..n {
        if s.index[v].is_none() {
            visit(&mut s, v);
        }
    }
    s.out
}

#[test]
fn the_check_sees_a_circle_and_grouped_imports() {
    assert!(
        sccs(&[vec![1], vec![0], vec![]])
            .iter()
            .any(|c| c.len() == 2)
    );
    assert!(
        sccs(&[vec![1], vec![2], vec![]])
            .iter()
            .all(|c| c.len() == 1)
    );
    let r = references(
        "wing::fit",
        "use crate::formats::{dltdv, fit_dir::write};\nuse super::rig::Rig;",
    );
    for want in [
        vec!["formats", "dltdv"],
        vec!["formats", "fit_dir", "write"],
        vec!["wing", "rig", "Rig"],
    ] {
        assert!(
            r.contains(&want.iter().map(|s| s.to_string()).collect()),
            "{want:?} not in {r:?}"
        );
    }
}

#[test]
fn capture_knows_nothing_of_sessions_or_wings() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    for (m, path) in modules(&src) {
        if !m.starts_with("capture") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for r in references(&m, without_tests(&text)) {
            assert!(
                !matches!(
                    r.first().map(String::as_str),
                    Some("session" | "wing" | "pipeline")
                ),
                "{m} imports {}",
                r.join("::")
            );
        }
    }
}
