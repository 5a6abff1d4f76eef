//! The top-level modules of `runtime/src` (and of the CLI crate's `src/`) depend on each other
//! one way: no module reaches, through any chain of `crate::` references, back to itself.
//!
//! A module is a file `X.rs` or a directory `X/` at the top of the source directory (`lib.rs` and
//! `main.rs`, the facades, are not modules here). Module `A` depends on `B` when a file of `A`
//! names `crate::B` (in a `use`, a path, a `crate::{B, ..}` group or a doc link), outside the
//! items marked `#[cfg(test)]`: unit tests may set up their cases with the layers above.
//! The dependencies' strongly connected components (Tarjan) of more than one module are the
//! cycles; the test fails with each cycle's edges and where each edge is written.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The first place an edge `from -> to` is written: file and line.
type Edges = BTreeMap<String, BTreeMap<String, String>>;

/// The top-level modules of the source directory `root`.
fn top_modules(root: &Path) -> BTreeSet<String> {
    let mut mods = BTreeSet::new();
    for entry in fs::read_dir(root).unwrap_or_else(|e| panic!("{}: {e}", root.display())) {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if path.is_dir() {
            mods.insert(name);
        } else if let Some(stem) = name.strip_suffix(".rs") {
            if stem != "lib" && stem != "main" {
                mods.insert(stem.to_string());
            }
        }
    }
    mods
}

/// Every `.rs` file under `dir`, sorted.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The index just past the string, char literal or comment that starts at `i`, or `None` when
/// none starts there (a lifetime `'a` is not a char literal).
fn skip_literal(s: &[u8], i: usize) -> Option<usize> {
    let n = s.len();
    let at = |k: usize| if k < n { s[k] } else { 0 };
    match s[i] {
        b'/' if at(i + 1) == b'/' => {
            let mut k = i;
            while k < n && s[k] != b'\n' {
                k += 1;
            }
            Some(k)
        }
        b'/' if at(i + 1) == b'*' => {
            let (mut k, mut depth) = (i + 2, 1);
            while k < n && depth > 0 {
                if s[k] == b'/' && at(k + 1) == b'*' {
                    depth += 1;
                    k += 2;
                } else if s[k] == b'*' && at(k + 1) == b'/' {
                    depth -= 1;
                    k += 2;
                } else {
                    k += 1;
                }
            }
            Some(k)
        }
        b'"' => {
            let mut k = i + 1;
            while k < n && s[k] != b'"' {
                k += if s[k] == b'\\' { 2 } else { 1 };
            }
            Some(k + 1)
        }
        b'r' if (i == 0 || !is_ident(s[i - 1])) && (at(i + 1) == b'"' || at(i + 1) == b'#') => {
            let mut k = i + 1;
            let mut hashes = 0;
            while at(k) == b'#' {
                hashes += 1;
                k += 1;
            }
            if at(k) != b'"' {
                return None;
            }
            k += 1;
            loop {
                if k >= n {
                    return Some(n);
                }
                if s[k] == b'"' && (1..=hashes).all(|h| at(k + h) == b'#') {
                    return Some(k + 1 + hashes);
                }
                k += 1;
            }
        }
        b'\'' if at(i + 1) == b'\\' => {
            let mut k = i + 2;
            while k < n && s[k] != b'\'' {
                k += 1;
            }
            Some(k + 1)
        }
        b'\'' if at(i + 2) == b'\'' => Some(i + 3),
        _ => None,
    }
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// The end of the item that starts at or after `i`: past its balanced `{ .. }` body, or past the
/// `;` that ends it.
fn item_end(s: &[u8], mut i: usize) -> usize {
    let mut depth = 0usize;
    while i < s.len() {
        if let Some(k) = skip_literal(s, i) {
            i = k;
            continue;
        }
        match s[i] {
            b'{' | b'(' | b'[' => depth += 1,
            b'}' | b')' | b']' => {
                depth = depth.saturating_sub(1);
                if depth == 0 && s[i] == b'}' {
                    return i + 1;
                }
            }
            b';' if depth == 0 => return i + 1,
            _ => {}
        }
        i += 1;
    }
    s.len()
}

/// `text` with every item marked `#[cfg(test)]` blanked out (newlines kept, so that line numbers
/// stay), and the names of the modules declared as `#[cfg(test)] mod name;` (their files are
/// test code too).
fn without_tests(text: &str) -> (String, Vec<String>) {
    const MARK: &str = "#[cfg(test)]";
    let mut s = text.as_bytes().to_vec();
    let mut test_files = Vec::new();
    let mut from = 0;
    while let Some(at) = text[from..].find(MARK).map(|k| k + from) {
        let end = item_end(text.as_bytes(), at + MARK.len());
        let item = &text[at + MARK.len()..end];
        let words: Vec<&str> = item.split_whitespace().collect();
        if let Some(p) = words.iter().position(|w| *w == "mod") {
            if let Some(name) = words.get(p + 1).and_then(|w| w.strip_suffix(';')) {
                test_files.push(name.to_string());
            }
        }
        for c in &mut s[at..end] {
            if *c != b'\n' {
                *c = b' ';
            }
        }
        from = end;
    }
    (String::from_utf8(s).unwrap(), test_files)
}

/// The modules named right after `crate::` in `text`, with their line numbers: `crate::a::b`
/// names `a`, `crate::{a::b, c}` names `a` and `c`.
fn crate_references(text: &str) -> Vec<(String, usize)> {
    let s = text.as_bytes();
    let line = |k: usize| 1 + s[..k].iter().filter(|&&c| c == b'\n').count();
    let ident_at = |mut k: usize| {
        while k < s.len() && s[k].is_ascii_whitespace() {
            k += 1;
        }
        let start = k;
        while k < s.len() && is_ident(s[k]) {
            k += 1;
        }
        (&text[start..k], k)
    };
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(at) = text[from..].find("crate::").map(|k| k + from) {
        from = at + "crate::".len();
        if at > 0 && is_ident(s[at - 1]) {
            continue; // `flexmb_crate::`, not this crate
        }
        let mut k = from;
        while k < s.len() && s[k].is_ascii_whitespace() {
            k += 1;
        }
        if k < s.len() && s[k] == b'{' {
            // A group: the first name of each top-level element.
            let mut depth = 0usize;
            let mut expect_name = true;
            while k < s.len() {
                match s[k] {
                    b'{' => {
                        depth += 1;
                        if depth == 1 {
                            expect_name = true;
                        }
                    }
                    b'}' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    b',' if depth == 1 => expect_name = true,
                    c if depth == 1 && expect_name && is_ident(c) => {
                        let (name, end) = ident_at(k);
                        out.push((name.to_string(), line(k)));
                        expect_name = false;
                        k = end;
                        continue;
                    }
                    _ => {}
                }
                k += 1;
            }
        } else {
            let (name, _) = ident_at(k);
            if !name.is_empty() {
                out.push((name.to_string(), line(k)));
            }
        }
    }
    out
}

/// The dependencies between the top-level modules of `root`.
fn dependencies(root: &Path) -> (BTreeSet<String>, Edges) {
    let mods = top_modules(root);
    let mut files = Vec::new();
    rust_files(root, &mut files);
    let texts: Vec<(PathBuf, String, Vec<String>)> = files
        .into_iter()
        .map(|f| {
            let text = fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            let (code, test_mods) = without_tests(&text);
            (f, code, test_mods)
        })
        .collect();
    // Files of modules declared `#[cfg(test)] mod name;`: `name.rs` or `name/` beside the
    // declaring file (or under its directory, for a non-`mod.rs` file).
    let mut test_paths: Vec<PathBuf> = Vec::new();
    for (f, _, test_mods) in &texts {
        let dir = f.parent().unwrap();
        let own = dir.join(f.file_stem().unwrap());
        for m in test_mods {
            for base in [dir.to_path_buf(), own.clone()] {
                test_paths.push(base.join(format!("{m}.rs")));
                test_paths.push(base.join(m));
            }
        }
    }
    let mut edges: Edges = mods.iter().map(|m| (m.clone(), BTreeMap::new())).collect();
    for (f, code, _) in &texts {
        if test_paths.iter().any(|t| f.starts_with(t)) {
            continue;
        }
        let rel = f.strip_prefix(root).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let top = first.strip_suffix(".rs").unwrap_or(&first).to_string();
        if !mods.contains(&top) {
            continue;
        }
        for (to, line) in crate_references(code) {
            if to != top && mods.contains(&to) {
                let at = format!("{}:{line}", rel.display());
                edges.get_mut(&top).unwrap().entry(to).or_insert(at);
            }
        }
    }
    (mods, edges)
}

/// The strongly connected components of more than one module (Tarjan's algorithm).
fn cycles(mods: &BTreeSet<String>, edges: &Edges) -> Vec<Vec<String>> {
    struct Tarjan<'a> {
        edges: &'a Edges,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        out: Vec<Vec<String>>,
    }
    impl<'a> Tarjan<'a> {
        fn visit(&mut self, v: &'a str) {
            let n = self.index.len();
            self.index.insert(v, n);
            self.low.insert(v, n);
            self.stack.push(v);
            for w in self.edges[v].keys() {
                let w = w.as_str();
                if !self.index.contains_key(w) {
                    self.visit(w);
                    let lw = self.low[w];
                    let lv = self.low.get_mut(v).unwrap();
                    *lv = (*lv).min(lw);
                } else if self.stack.contains(&w) {
                    let iw = self.index[w];
                    let lv = self.low.get_mut(v).unwrap();
                    *lv = (*lv).min(iw);
                }
            }
            if self.low[v] == self.index[v] {
                let mut comp = Vec::new();
                loop {
                    let w = self.stack.pop().unwrap();
                    comp.push(w.to_string());
                    if w == v {
                        break;
                    }
                }
                if comp.len() > 1 {
                    comp.sort();
                    self.out.push(comp);
                }
            }
        }
    }
    let mut t = Tarjan {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        out: Vec::new(),
    };
    for m in mods {
        if !t.index.contains_key(m.as_str()) {
            t.visit(m);
        }
    }
    t.out
}

/// Each cycle of the source directory `dir` (relative to this crate), with its edges.
fn report(dir: &str) -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let (mods, edges) = dependencies(&root);
    assert!(
        mods.len() > 3,
        "{}: too few modules found ({mods:?})",
        root.display()
    );
    cycles(&mods, &edges)
        .into_iter()
        .map(|comp| {
            let mut s = format!(
                "{dir}: cycle of {} modules: {}",
                comp.len(),
                comp.join(", ")
            );
            for a in &comp {
                for (b, at) in &edges[a] {
                    if comp.contains(b) {
                        s += &format!("\n  {a} -> {b}  ({at})");
                    }
                }
            }
            s
        })
        .collect()
}

#[test]
fn runtime_modules_have_no_import_cycle() {
    let found = report("src");
    assert!(found.is_empty(), "\n{}", found.join("\n"));
}

#[test]
fn cli_modules_have_no_import_cycle() {
    let found = report("../src");
    assert!(found.is_empty(), "\n{}", found.join("\n"));
}

#[test]
fn the_check_sees_references_and_cycles() {
    let text = "use crate::a::X;\n/// [`crate::b`]\nuse crate::{c::Y, d};\n\
                #[cfg(test)]\nmod tests { use crate::e; fn f() { let _ = '{'; } }\n\
                fn g() { crate::f::h(); }\n";
    let (code, _) = without_tests(text);
    let names: Vec<String> = crate_references(&code)
        .into_iter()
        .map(|(m, _)| m)
        .collect();
    assert_eq!(names, ["a", "b", "c", "d", "f"]);
    let mods: BTreeSet<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
    let mut edges: Edges = mods.iter().map(|m| (m.clone(), BTreeMap::new())).collect();
    for (from, to) in [("a", "b"), ("b", "c"), ("c", "a")] {
        edges
            .get_mut(from)
            .unwrap()
            .insert(to.to_string(), String::new());
    }
    assert_eq!(cycles(&mods, &edges), [["a", "b", "c"]]);
    edges.get_mut("c").unwrap().clear();
    assert!(cycles(&mods, &edges).is_empty());
}
