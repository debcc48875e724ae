//! The crate's layering, checked on its source (ARCHITECTURE.md, "Modules"):
//! a module imports only modules of lower layers, so there is no import
//! circle; only `gpu` names `ash`/`vk`; only `cli` uses `anyhow`.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

/// Each top-level module of `src/` and its layer; a module may use only
/// modules of a strictly lower layer.
const LAYERS: &[(&str, u32)] = &[
    ("math", 0),
    ("anim", 1),
    ("mesh", 1),
    ("camera", 1),
    ("scene", 2),
    ("flat", 3),
    ("bind", 4),
    ("cpu", 4),
    ("skin", 4),
    ("compare", 5),
    ("output", 5),
    ("pick", 5),
    ("gpu", 6),
    ("headless", 7),
    ("view", 8),
    ("bench", 8),
    ("plot", 9),
    ("cli", 10),
];

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read src") {
        let p = e.expect("dir entry").path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The source without `//` comments (doc links name modules too).
fn code(text: &str) -> String {
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Top-level modules a file names through `crate::`: `crate::x::…` and
/// the first path segment of every item of a `use crate::{…}` group.
fn crate_refs(code: &str) -> Vec<String> {
    let mut refs = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // Walk the group, taking names at brace depth 0 after `{` or `,`.
            let (mut depth, mut expect_name, mut name) = (0i32, true, String::new());
            for c in group.chars() {
                match c {
                    '{' => {
                        depth += 1;
                        expect_name = false;
                    }
                    '}' if depth == 0 => break,
                    c if !expect_name && (c.is_alphanumeric() || c == '_') => {}
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        if !name.is_empty() {
                            refs.push(std::mem::take(&mut name));
                        }
                        expect_name = true;
                    }
                    c if expect_name && (c.is_alphanumeric() || c == '_') => name.push(c),
                    _ => {
                        if !name.is_empty() {
                            refs.push(std::mem::take(&mut name));
                            expect_name = false;
                        }
                    }
                }
            }
            if !name.is_empty() {
                refs.push(name);
            }
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            refs.push(name);
        }
    }
    refs
}

fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).expect("under src");
    let first = rel.components().next().expect("a component");
    first
        .as_os_str()
        .to_string_lossy()
        .trim_end_matches(".rs")
        .to_string()
}

#[test]
fn modules_import_only_lower_layers() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let layers: BTreeMap<&str, u32> = LAYERS.iter().copied().collect();
    let mut files = Vec::new();
    sources(&src, &mut files);
    let mut violations = Vec::new();
    for f in &files {
        let module = module_of(&src, f);
        if module == "lib" || module == "main" {
            continue;
        }
        let Some(&own) = layers.get(module.as_str()) else {
            panic!(
                "{}: module `{module}` has no layer in tests/layers.rs (and ARCHITECTURE.md)",
                f.display()
            );
        };
        let text = std::fs::read_to_string(f).expect("read source");
        for r in crate_refs(&code(&text)) {
            if r == module || r == "self" || r.is_empty() {
                continue;
            }
            match layers.get(r.as_str()) {
                Some(&l) if l < own => {}
                Some(&l) => violations.push(format!(
                    "{}: `{module}` (layer {own}) uses `crate::{r}` (layer {l})",
                    f.strip_prefix(&src).unwrap().display()
                )),
                None => {} // an item of the crate root
            }
        }
    }
    assert!(
        violations.is_empty(),
        "imports against the layering:\n{}",
        violations.join("\n")
    );
}

#[test]
fn the_layering_check_sees_grouped_imports() {
    let refs = crate_refs(
        "use crate::{\n    anim::{Clip, Wrap},\n    bind::Binding,\n    cpu, flat::{self, Flat},\n};\nlet x = crate::math::U;",
    );
    assert_eq!(refs, ["anim", "bind", "cpu", "flat", "math"]);
}

#[test]
fn only_gpu_names_vulkan_and_only_cli_uses_anyhow() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    let mut violations = Vec::new();
    for f in &files {
        let module = module_of(&src, f);
        let text = code(&std::fs::read_to_string(f).expect("read source"));
        let rel = f.strip_prefix(&src).unwrap().display().to_string();
        if module != "gpu" && (text.contains("ash::") || text.contains("vk::")) {
            violations.push(format!("{rel} names ash/vk outside gpu"));
        }
        if module != "cli" && text.contains("anyhow") {
            violations.push(format!("{rel} uses anyhow outside cli"));
        }
    }
    assert!(violations.is_empty(), "{}", violations.join("\n"));
}

/// The longest functions of `src/`, longest first: (lines from `fn` to its
/// closing brace at the same indentation, file, name, first line).
fn function_lengths() -> Vec<(usize, String, String, usize)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    let mut out = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).expect("read a source file");
        let lines: Vec<&str> = text.lines().collect();
        for (i, l) in lines.iter().enumerate() {
            let indent = l.len() - l.trim_start().len();
            let t = l.trim_start();
            let t = t
                .strip_prefix("pub(crate) ")
                .or_else(|| t.strip_prefix("pub(super) "))
                .or_else(|| t.strip_prefix("pub "))
                .unwrap_or(t);
            let t = t.strip_prefix("unsafe ").unwrap_or(t);
            let Some(rest) = t.strip_prefix("fn ") else {
                continue;
            };
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            // A declaration without a body (a trait's) ends in `;`.
            let Some(open) = (i..lines.len()).find(|&j| {
                let l = lines[j].trim_end();
                l.ends_with('{') || l.ends_with(';')
            }) else {
                continue;
            };
            if lines[open].trim_end().ends_with(';') {
                continue;
            }
            let close = (open + 1..lines.len()).find(|&j| {
                let l = lines[j];
                l.len() - l.trim_start().len() == indent && l.trim_start().starts_with('}')
            });
            if let Some(close) = close {
                let shown = f.strip_prefix(&src).unwrap_or(&f).display().to_string();
                out.push((close - i + 1, shown, name, i + 1));
            }
        }
    }
    out.sort_by_key(|f| std::cmp::Reverse(f.0));
    out
}

/// No function in `src/` is longer than 150 lines (issue 25's tidy house);
/// prints the five longest.
#[test]
fn no_function_is_longer_than_150_lines() {
    let lengths = function_lengths();
    for (n, file, name, line) in lengths.iter().take(5) {
        println!("{n} lines: src/{file}:{line} fn {name}");
    }
    let long: Vec<String> = lengths
        .iter()
        .filter(|f| f.0 > 150)
        .map(|(n, file, name, line)| format!("src/{file}:{line} fn {name}: {n} lines"))
        .collect();
    assert!(
        long.is_empty(),
        "functions over 150 lines:\n{}",
        long.join("\n")
    );
}
