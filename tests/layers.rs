//! The top-level modules of `src/` form layers that point one way: every
//! `crate::` path in a module names a module below it in [`LAYERS`], so
//! there is no cycle (search ↔ report, limits ↔ scenario were ones) and no
//! new edge that goes up. A module missing from the list fails too.

use std::collections::BTreeSet;
use std::path::Path;

/// Bottom to top; a module may use only modules before it.
const LAYERS: [&str; 18] = [
    "console",
    "rng",
    "real",
    "linalg",
    "limits",
    "model",
    "metrics",
    "integration",
    "scenario",
    "backends",
    "store",
    "space",
    "search",
    "report",
    "fit",
    "sweep",
    "cli",
    "main",
];

/// The top-level module a file under `src/` belongs to.
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_string()
}

fn files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The modules a source text names through `crate::x` (also inside
/// `use crate::{x, y::z}` groups), comments excluded.
fn uses(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let code: String = text
        .lines()
        .map(|l| l.split("//").next().unwrap())
        .collect::<Vec<_>>()
        .join("\n");
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    for (i, _) in code.match_indices("crate::") {
        let rest = code[i + "crate::".len()..].trim_start();
        if let Some(group) = rest.strip_prefix('{') {
            // Top-level names of the group: split at depth-0 commas.
            let (mut depth, mut start) = (0, 0);
            for (j, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => {
                        out.insert(ident(group[start..j].trim()));
                        break;
                    }
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.insert(ident(group[start..j].trim()));
                        start = j + 1;
                    }
                    _ => {}
                }
            }
        } else {
            out.insert(ident(rest));
        }
    }
    out.remove("");
    out
}

/// `(from, to)` for every cross-module `crate::` path in `src/`.
fn edges() -> BTreeSet<(String, String)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut all = Vec::new();
    files(&src, &mut all);
    let mut edges = BTreeSet::new();
    for f in all {
        let from = module_of(&src, &f);
        if from == "lib" {
            continue; // declares the modules
        }
        for to in uses(&std::fs::read_to_string(&f).unwrap()) {
            if to != from {
                edges.insert((from.clone(), to));
            }
        }
    }
    edges
}

#[test]
fn the_parser_sees_grouped_and_plain_paths() {
    let text =
        "use crate::a::B;\n// crate::comment\nuse crate::{c::{d, e}, f};\nlet x = crate::g::h(1);";
    let got: Vec<String> = uses(text).into_iter().collect();
    assert_eq!(got, ["a", "c", "f", "g"]);
}

#[test]
fn every_module_uses_only_the_layers_below_it() {
    let rank = |m: &str| LAYERS.iter().position(|l| *l == m);
    let edges = edges();
    assert!(edges.len() > 30, "too few edges found: {edges:?}");
    let mut bad = Vec::new();
    for (from, to) in &edges {
        match (rank(from), rank(to)) {
            (Some(a), Some(b)) if b < a => {}
            (None, _) => bad.push(format!("{from} is not in LAYERS")),
            (_, None) => bad.push(format!("{to} (used by {from}) is not in LAYERS")),
            _ => bad.push(format!("{from} → {to} points up or sideways")),
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}
