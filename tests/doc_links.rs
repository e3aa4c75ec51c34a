//! Every relative markdown link and every `docs/….md#anchor` citation in `src/`, `README.md`,
//! `CHANGELOG.md`, `docs/`, `benches/` and `examples/` resolves to a file that exists and, with
//! an anchor, to a heading of that file (this file, which holds deliberately broken examples, is
//! skipped) (GitHub's anchor rule: lower case, punctuation dropped,
//! spaces to hyphens). In Rust files only comments are read.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Files to check: Rust sources and markdown under the given directories, and top-level docs.
fn files() -> Vec<PathBuf> {
    let mut out = vec![root().join("README.md"), root().join("CHANGELOG.md")];
    for dir in ["src", "docs", "benches", "examples", "tests"] {
        walk(&root().join(dir), &mut out);
    }
    out
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            walk(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs" || x == "md") && !p.ends_with("tests/doc_links.rs") {
            out.push(p);
        }
    }
}

/// The comments of a Rust source (`//`, `///`, `//!` to the end of the line), line for line;
/// links in string literals (test data, generated reports) are not citations of this file.
fn comments(rs: &str) -> String {
    rs.lines().map(|l| l.find("//").map_or("", |i| &l[i..])).collect::<Vec<_>>().join("\n")
}

/// GitHub's anchor of a heading.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// Anchors of every heading of a markdown file (outside code fences), with GitHub's `-1`, `-2`
/// suffixes for repeats.
fn anchors(md: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut fence = false;
    for line in md.lines() {
        if line.trim_start().starts_with("```") {
            fence = !fence;
            continue;
        }
        if fence {
            continue;
        }
        let t = line.trim_start();
        if t.starts_with('#') {
            let h = t.trim_start_matches('#');
            if h.starts_with(' ') {
                let s = slug(h);
                let mut a = s.clone();
                let mut n = 0;
                while out.contains(&a) {
                    n += 1;
                    a = format!("{s}-{n}");
                }
                out.insert(a);
            }
        }
    }
    out
}

/// `(target, line)` of every markdown link `[text](target)` in `text`.
fn links(text: &str) -> Vec<(String, usize)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(j) = after.find(')') else { break };
            out.push((after[..j].trim().to_string(), n + 1));
            rest = &after[j..];
        }
    }
    out
}

/// `(target, line)` of every bare citation `docs/NAME.md#anchor` (outside link syntax), taken
/// relative to the repository root.
fn citations(text: &str) -> Vec<(String, usize)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut from = 0;
        while let Some(i) = line[from..].find("docs/") {
            let start = from + i;
            let tail: String =
                line[start..].chars().take_while(|c| c.is_alphanumeric() || "/._-#".contains(*c)).collect();
            let in_link = line[..start].ends_with("](") || line[..start].ends_with('/');
            if !in_link && tail.contains(".md#") {
                out.push((tail.trim_end_matches(['.', ',']).to_string(), n + 1));
            }
            from = start + 5;
        }
    }
    out
}

fn check(base: &Path, from: &Path, target: &str, line: usize, errors: &mut Vec<String>) {
    if target.is_empty()
        || target.contains("://")
        || target.starts_with("mailto:")
        || target.starts_with('<')
        || target.contains(' ')
    {
        return;
    }
    let (path, anchor) = match target.split_once('#') {
        Some((p, a)) => (p, Some(a)),
        None => (target, None),
    };
    // Intra-doc links of rustdoc (`[x](crate::y)`, `[x](self)`) are checked by rustdoc itself.
    if from.extension().is_some_and(|e| e == "rs") && !path.is_empty() && !path.contains('/') && !path.contains('.') {
        return;
    }
    let file = if path.is_empty() { from.to_path_buf() } else { base.join(path) };
    let shown = from.strip_prefix(root()).unwrap_or(from).display().to_string();
    if !file.exists() {
        errors.push(format!("{shown}:{line}: `{target}`: no file {}", file.display()));
        return;
    }
    if let Some(a) = anchor {
        let md = std::fs::read_to_string(&file).unwrap_or_default();
        if !anchors(&md).contains(a) {
            errors.push(format!("{shown}:{line}: `{target}`: no heading with anchor #{a} in {}", file.display()));
        }
    }
}

#[test]
fn every_relative_link_and_docs_citation_resolves() {
    let mut errors = Vec::new();
    let mut checked = 0;
    for f in files() {
        let text = std::fs::read_to_string(&f).unwrap();
        let text = if f.extension().is_some_and(|e| e == "rs") { comments(&text) } else { text };
        let dir = f.parent().unwrap().to_path_buf();
        for (target, line) in links(&text) {
            check(&dir, &f, &target, line, &mut errors);
            checked += 1;
        }
        for (target, line) in citations(&text) {
            check(&root(), &f, &target, line, &mut errors);
            checked += 1;
        }
    }
    assert!(checked > 50, "only {checked} links found: is the scanner broken?");
    assert!(errors.is_empty(), "{} broken link(s):\n{}", errors.len(), errors.join("\n"));
}

#[test]
fn the_checker_catches_broken_links() {
    // A link to a missing heading and one to a missing file are reported; good ones are not.
    let md = "# Title\n\n## Grids and bins\n\n```\n# not a heading\n```\n";
    let a = anchors(md);
    assert!(a.contains("grids-and-bins") && a.contains("title") && !a.contains("not-a-heading"));
    assert_eq!(
        slug("1. Series, complex modes and the Fourier transform"),
        "1-series-complex-modes-and-the-fourier-transform"
    );
    assert_eq!(slug("SE(2) and chains"), "se2-and-chains");
    let mut errors = Vec::new();
    let readme = root().join("README.md");
    check(&root(), &readme, "docs/conventions.md#grids-and-bins", 1, &mut errors);
    assert!(errors.is_empty(), "{errors:?}");
    check(&root(), &readme, "docs/conventions.md#no-such-heading", 2, &mut errors);
    check(&root(), &readme, "docs/no-such-file.md", 3, &mut errors);
    assert_eq!(errors.len(), 2, "{errors:?}");
    assert_eq!(links("see [a](b.md#c) and [d](e)"), vec![("b.md#c".to_string(), 1), ("e".to_string(), 1)]);
    assert_eq!(citations("cited as docs/conventions.md#links."), vec![("docs/conventions.md#links".to_string(), 1)]);
}
