//! The console examples of README.md, docs/commands.md, docs/load-and-identify.md and
//! docs/plant-and-tension.md,
//! run on the real binary from the repository root and compared line by line with what the
//! docs print (stdout and stderr together, as a terminal shows them; trailing spaces ignored),
//! so the docs cannot drift from the code. A `? N` line after the command is the expected exit
//! code (default 0). Blocks marked `console,ignore` (simulated tracking and weighing, which
//! change with the plant) are left out.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

struct Example {
    place: String,
    args: Vec<String>,
    code: i32,
    expected: Vec<String>,
}

fn examples(doc: &str) -> Vec<Example> {
    let text = std::fs::read_to_string(format!("{ROOT}/{doc}")).unwrap();
    let mut out = Vec::new();
    let mut lines = text.lines().enumerate();
    while let Some((n, line)) = lines.next() {
        if line.trim_end() != "```console" {
            continue;
        }
        let mut current: Option<Example> = None;
        for (m, l) in lines.by_ref() {
            if l.starts_with("```") {
                break;
            }
            if let Some(cmd) = l.strip_prefix("$ ") {
                out.extend(current.take());
                let mut words = cmd.split_whitespace().map(str::to_string);
                assert_eq!(words.next().as_deref(), Some("smarod"), "{doc}:{}", m + 1);
                current = Some(Example {
                    place: format!("{doc}:{}", n + 1),
                    args: words.collect(),
                    code: 0,
                    expected: Vec::new(),
                });
            } else if let Some(e) = current.as_mut() {
                match l.strip_prefix("? ") {
                    Some(code) if e.expected.is_empty() => e.code = code.trim().parse().unwrap(),
                    _ => e.expected.push(l.trim_end().to_string()),
                }
            }
        }
        out.extend(current);
    }
    out
}

fn run(e: &Example) {
    // One pipe for stdout and stderr, in the order the binary writes them.
    let out = Command::new("sh")
        .arg("-c")
        .arg("exec \"$0\" \"$@\" 2>&1")
        .arg(env!("CARGO_BIN_EXE_smarod"))
        .args(&e.args)
        .current_dir(ROOT)
        .output()
        .expect("run smarod");
    let text = String::from_utf8_lossy(&out.stdout);
    let got: Vec<String> = text.lines().map(|l| l.trim_end().to_string()).collect();
    assert_eq!(out.status.code(), Some(e.code), "{}: {text}", e.place);
    assert_eq!(got, e.expected, "{}: smarod {}", e.place, e.args.join(" "));
}

#[test]
fn readme_console_examples_print_what_the_readme_says() {
    let all = examples("README.md");
    assert_eq!(all.len(), 3, "fk, ik and identify");
    all.iter().for_each(run);
}

#[test]
fn commands_console_examples_print_what_the_doc_says() {
    let all = examples("docs/commands.md");
    assert!(!all.is_empty());
    all.iter().for_each(run);
}

/// The README stays a manual a newcomer reads in ten minutes (issue #21: at most 250 lines),
/// and every page it and docs/ link to exists.
#[test]
fn readme_is_short_and_its_links_and_the_docs_links_resolve() {
    let readme = std::fs::read_to_string(format!("{ROOT}/README.md")).unwrap();
    let lines = readme.lines().count();
    assert!(
        lines <= 250,
        "README.md has {lines} lines, the limit is 250"
    );
    let mut docs = vec!["README.md".to_string()];
    for entry in std::fs::read_dir(format!("{ROOT}/docs")).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if name.ends_with(".md") {
            docs.push(format!("docs/{name}"));
        }
    }
    let mut missing = Vec::new();
    for doc in &docs {
        let text = std::fs::read_to_string(format!("{ROOT}/{doc}")).unwrap();
        let dir = std::path::Path::new(doc).parent().unwrap().to_path_buf();
        // Markdown links `](target)` that are not web addresses or in-page anchors.
        for (i, _) in text.match_indices("](") {
            let rest = &text[i + 2..];
            let Some(end) = rest.find(')') else { continue };
            let target = rest[..end].split('#').next().unwrap_or_default();
            if target.is_empty() || target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            let path = std::path::Path::new(ROOT).join(&dir).join(target);
            if !path.exists() {
                missing.push(format!("{doc}: {target}"));
            }
        }
    }
    assert!(missing.is_empty(), "links to nothing: {missing:?}");
}

#[test]
fn load_and_identify_console_examples_print_what_the_doc_says() {
    let all = examples("docs/load-and-identify.md");
    assert!(!all.is_empty());
    all.iter().for_each(run);
}

#[test]
fn plant_and_tension_console_examples_print_what_the_doc_says() {
    let all = examples("docs/plant-and-tension.md");
    assert_eq!(all.len(), 2, "plant-step and tension-track");
    all.iter().for_each(run);
}
