//! The module graph is a DAG in the order of a calibration: a module of
//! `src/` may name (`crate::…`) only the modules listed before it here.
//! Numerics never import `io` (files) or `report` (formatting), and the
//! constant model never imports an algorithm.

use std::path::Path;

/// Top-level modules of the library, lowest first.
const ORDER: [&str; 14] = [
    "error",
    "se3",
    "linalg",
    "robot",
    "kinematics",
    "error_model",
    "ik",
    "plan",
    "measurement",
    "identification",
    "compensation",
    "study",
    "io",
    "report",
];

fn rank(module: &str) -> Option<usize> {
    // `crate::Result` and `crate::Error` are the facade's re-exports of `error`
    let module = match module {
        "Result" | "Error" => "error",
        m => m,
    };
    ORDER.iter().position(|m| *m == module)
}

/// The part of a file that builds into the library: unit-test modules
/// (`#[cfg(test)] mod …`, last in a file by convention) may use any module.
fn library_part(text: &str) -> &str {
    text.find("#[cfg(test)]\nmod").map_or(text, |i| &text[..i])
}

/// Every `crate::name` in `text`.
fn crate_paths(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (i, _) in text.match_indices("crate::") {
        let rest = &text[i + 7..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        if !name.is_empty() {
            out.push(name);
        }
    }
    out
}

fn visit(dir: &Path, files: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            visit(&p, files);
        } else if p.extension().is_some_and(|x| x == "rs") {
            files.push(p);
        }
    }
}

#[test]
fn module_graph_follows_the_calibration_order() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    visit(&src, &mut files);
    let mut violations = Vec::new();
    let mut seen = 0;
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        let Some(r) = rank(&top) else {
            // lib.rs (the facade), main.rs and cli/ (the binary) may use anything
            assert!(
                ["lib", "main", "cli"].contains(&top.as_str()),
                "{}: top-level module '{top}' is not in ORDER",
                rel.display()
            );
            continue;
        };
        seen += 1;
        let text = std::fs::read_to_string(f).unwrap();
        for name in crate_paths(library_part(&text)) {
            match rank(&name) {
                Some(d) if d > r => violations.push(format!(
                    "{} ({top}) imports crate::{name}, which comes after it",
                    rel.display()
                )),
                Some(_) => {}
                None => violations.push(format!(
                    "{} names crate::{name}, not a module of ORDER",
                    rel.display()
                )),
            }
        }
    }
    assert!(seen > 20, "only {seen} module files found");
    assert!(violations.is_empty(), "{}", violations.join("\n"));
}

#[test]
fn the_checker_sees_a_violation() {
    // the scanner itself: a path to a later module is found
    let paths = crate_paths("use crate::io::read_poses; let x = crate::se3::exp_se3;");
    assert_eq!(paths, vec!["io".to_string(), "se3".to_string()]);
    assert!(rank("io") > rank("identification"));
}
