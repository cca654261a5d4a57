//! The documents stay true to the repository:
//!
//! - every relative link in README.md and docs/*.md resolves to a file inside the repository
//!   (a clone is all a new lab gets: nothing may point outside it);
//! - every screen capture in docs/OPERATOR.md, a fenced block introduced by
//!   `<!-- snapshot: tests/snapshots/NAME.snap -->`, is exactly the screen text of that snapshot
//!   now, so the guide changes when the screens do.
//!
//! To refresh the captures after a change of the screens (the snapshots reviewed and accepted
//! first): `FLUTTERLAB_UPDATE_DOCS=1 cargo test --release --test docs`, then review the diff of
//! docs/OPERATOR.md.

use std::path::{Component, Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const GUIDE: &str = "docs/OPERATOR.md";
const UPDATE_VAR: &str = "FLUTTERLAB_UPDATE_DOCS";

fn root() -> PathBuf {
    PathBuf::from(ROOT)
}

/// README.md and every Markdown file in docs/, as paths relative to the repository.
fn documents() -> Vec<PathBuf> {
    let mut docs = vec![PathBuf::from("README.md")];
    let dir = root().join("docs");
    let mut found: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("a directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .map(|p| PathBuf::from("docs").join(p.file_name().expect("a file name")))
        .collect();
    found.sort();
    docs.extend(found);
    docs
}

fn read(rel: &Path) -> String {
    let path = root().join(rel);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A link target found in a document, with its line (1-based).
#[derive(Debug, Clone, PartialEq)]
struct Link {
    line: usize,
    target: String,
}

/// The text of a line outside inline code spans (a span's backticks and contents are blanked).
fn without_code_spans(line: &str) -> String {
    let chars: Vec<char> = line.chars().collect();
    let mut out = String::with_capacity(line.len());
    let mut i = 0;
    while i < chars.len() {
        if chars[i] == '`' {
            let run = chars[i..].iter().take_while(|c| **c == '`').count();
            // The closing run of the same length, if any.
            let mut j = i + run;
            let mut close = None;
            while j < chars.len() {
                if chars[j] == '`' {
                    let r = chars[j..].iter().take_while(|c| **c == '`').count();
                    if r == run {
                        close = Some(j);
                        break;
                    }
                    j += r;
                } else {
                    j += 1;
                }
            }
            match close {
                Some(j) => {
                    out.extend(std::iter::repeat_n(' ', j + run - i));
                    i = j + run;
                }
                None => {
                    out.extend(&chars[i..i + run]);
                    i += run;
                }
            }
        } else {
            out.push(chars[i]);
            i += 1;
        }
    }
    out
}

/// The destination of an inline link starting just after its `(`: `<...>` or up to the first
/// blank or the `)` that balances.
fn destination(rest: &str) -> Option<String> {
    let rest = rest.trim_start();
    if let Some(inner) = rest.strip_prefix('<') {
        return inner.find('>').map(|end| inner[..end].to_string());
    }
    let mut depth = 0usize;
    for (i, c) in rest.char_indices() {
        match c {
            '(' => depth += 1,
            ')' if depth == 0 => return Some(rest[..i].to_string()),
            ')' => depth -= 1,
            c if c.is_whitespace() => return Some(rest[..i].to_string()),
            _ => {}
        }
    }
    None
}

/// Every link target in a Markdown text: inline links and images `[..](target)`, reference
/// definitions `[name]: target`, and HTML `href="..."` / `src="..."`. Fenced code blocks and
/// inline code are not Markdown and are skipped; so are HTML comments.
fn links(text: &str) -> Vec<Link> {
    let mut out = Vec::new();
    let mut fence: Option<String> = None;
    for (n, raw) in text.lines().enumerate() {
        let line = n + 1;
        let trimmed = raw.trim_start();
        let indent = raw.len() - trimmed.len();
        if let Some(f) = &fence {
            // A fence closes with a run of at least as many of its characters, and nothing else.
            let c = f.chars().next().expect("a fence character");
            let run = trimmed.chars().take_while(|x| *x == c).count();
            if indent < 4 && run >= f.len() && trimmed[run..].trim().is_empty() {
                fence = None;
            }
            continue;
        }
        if indent < 4 && (trimmed.starts_with("```") || trimmed.starts_with("~~~")) {
            let c = trimmed.chars().next().expect("a fence character");
            fence = Some(trimmed.chars().take_while(|x| *x == c).collect());
            continue;
        }
        if trimmed.starts_with("<!--") {
            continue;
        }
        let body = without_code_spans(raw);
        // Reference definitions.
        let t = body.trim_start();
        if t.starts_with('[')
            && let Some(close) = t.find("]:")
            && !t[1..close].contains(']')
        {
            let target = t[close + 2..].split_whitespace().next().unwrap_or("");
            let target = target.trim_start_matches('<').trim_end_matches('>');
            if !target.is_empty() {
                out.push(Link {
                    line,
                    target: target.to_string(),
                });
            }
            continue;
        }
        // Inline links and images.
        let mut from = 0;
        while let Some(i) = body[from..].find("](") {
            let start = from + i + 2;
            if let Some(target) = destination(&body[start..]) {
                out.push(Link { line, target });
            }
            from = start;
        }
        // HTML attributes.
        for attr in ["href=\"", "src=\""] {
            let mut from = 0;
            while let Some(i) = body[from..].find(attr) {
                let start = from + i + attr.len();
                if let Some(end) = body[start..].find('"') {
                    out.push(Link {
                        line,
                        target: body[start..start + end].to_string(),
                    });
                }
                from = start;
            }
        }
    }
    out
}

/// `https:`, `mailto:` and the like: not a file of the repository.
fn has_scheme(target: &str) -> bool {
    match target.find(':') {
        Some(i) if i > 0 => {
            let scheme = &target[..i];
            scheme
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic())
                && scheme
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'))
        }
        _ => false,
    }
}

/// `%20` and the other escapes of a link's path.
fn percent_decoded(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let escaped = (bytes[i] == b'%' && i + 2 < bytes.len())
            .then(|| std::str::from_utf8(&bytes[i + 1..i + 3]).ok())
            .flatten()
            .and_then(|hex| u8::from_str_radix(hex, 16).ok());
        match escaped {
            Some(v) => {
                out.push(v);
                i += 3;
            }
            None => {
                out.push(bytes[i]);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Checks one link of the document `doc` (relative to `root`): what is wrong with it, if
/// anything. Links with a scheme and links to a place in the same document are not files.
fn check_link(root: &Path, doc: &Path, target: &str) -> Result<(), String> {
    if has_scheme(target) || target.starts_with('#') || target.is_empty() {
        return Ok(());
    }
    let path = target.split(['#', '?']).next().unwrap_or("");
    let path = percent_decoded(path);
    if path.starts_with('/') || path.starts_with('\\') {
        return Err("is an absolute path; link relative to the document".into());
    }
    // Resolve lexically against the document's folder, never leaving the repository.
    let mut parts: Vec<String> = doc
        .parent()
        .map(|p| {
            p.components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    for c in Path::new(&path).components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if parts.pop().is_none() {
                    return Err("goes outside the repository".into());
                }
            }
            Component::Normal(s) => parts.push(s.to_string_lossy().into_owned()),
            Component::RootDir | Component::Prefix(_) => {
                return Err("is an absolute path; link relative to the document".into());
            }
        }
    }
    let resolved = parts.iter().fold(root.to_path_buf(), |p, s| p.join(s));
    if !resolved.exists() {
        return Err(format!("names {}, which does not exist", parts.join("/")));
    }
    // Through symbolic links too.
    let real = resolved
        .canonicalize()
        .map_err(|e| format!("cannot be resolved: {e}"))?;
    let real_root = root.canonicalize().expect("the repository resolves");
    if !real.starts_with(&real_root) {
        return Err(format!(
            "resolves to {}, outside the repository",
            real.display()
        ));
    }
    Ok(())
}

/// Every problem with the links of a document, as `doc:line: link `target` ...`.
fn link_problems(root: &Path, doc: &Path, text: &str) -> Vec<String> {
    links(text)
        .into_iter()
        .filter_map(|l| {
            check_link(root, doc, &l.target)
                .err()
                .map(|why| format!("{}:{}: link `{}` {why}", doc.display(), l.line, l.target))
        })
        .collect()
}

#[test]
fn every_relative_link_resolves_inside_the_repository() {
    let docs = documents();
    for want in ["docs/PHYSICS.md", "docs/OPERATOR.md", "docs/PROTOCOL.md"] {
        assert!(
            docs.contains(&PathBuf::from(want)),
            "{want} is missing from the repository"
        );
    }
    let mut problems = Vec::new();
    let mut checked = 0;
    for doc in &docs {
        let text = read(doc);
        checked += links(&text).len();
        problems.extend(link_problems(&root(), doc, &text));
    }
    assert!(
        checked > 0,
        "no links found in {docs:?}: the scanner is broken"
    );
    assert!(
        problems.is_empty(),
        "links that do not resolve to a file inside the repository (a clone is all a reader \
         has; link to files in the repository, relative to the document):\n{}",
        problems.join("\n")
    );
}

#[test]
fn the_readme_links_every_document() {
    let readme = read(Path::new("README.md"));
    let targets: Vec<String> = links(&readme).into_iter().map(|l| l.target).collect();
    for doc in ["docs/PHYSICS.md", "docs/OPERATOR.md", "docs/PROTOCOL.md"] {
        assert!(
            targets.iter().any(|t| t.split('#').next() == Some(doc)),
            "README.md does not link {doc} (its Documents section should)"
        );
    }
}

#[test]
fn the_link_checker_catches_what_it_should() {
    let text = "\
[fine](README.md) and [fine too](./docs/PHYSICS.md#structure) and [web](https://example.org)\n\
[up and out](../outside.md)\n\
[missing](docs/NOPE.md)\n\
[absolute](/etc/passwd)\n\
![image up](../../x.png)\n\
[ref]: ../elsewhere.md\n\
<a href=\"../up.html\">x</a>\n\
`[in code](../ignored.md)` and [anchor](#here)\n\
```text\n\
[in a fence](../ignored.md)\n\
```\n\
[after the fence](../counted.md)\n";
    let problems = link_problems(&root(), Path::new("README.md"), text);
    let lines: Vec<&str> = problems
        .iter()
        .map(|p| p.split(": link").next().unwrap())
        .collect();
    assert_eq!(
        lines,
        [
            "README.md:2",
            "README.md:3",
            "README.md:4",
            "README.md:5",
            "README.md:6",
            "README.md:7",
            "README.md:12"
        ],
        "{problems:#?}"
    );
    assert!(
        problems[0].contains("goes outside the repository"),
        "{}",
        problems[0]
    );
    assert!(problems[1].contains("does not exist"), "{}", problems[1]);
    assert!(problems[2].contains("absolute path"), "{}", problems[2]);
    // From docs/, one level up is still inside.
    assert!(link_problems(&root(), Path::new("docs/OPERATOR.md"), "[r](../README.md)").is_empty());
    assert_eq!(
        link_problems(
            &root(),
            Path::new("docs/OPERATOR.md"),
            "[r](../../README.md)"
        )
        .len(),
        1
    );
}

/// A capture in the guide: the snapshot it names, and its lines (0-based, the fenced block's
/// contents, fences excluded).
#[derive(Debug)]
struct Capture {
    /// Line (1-based) of the `<!-- snapshot: ... -->` comment.
    line: usize,
    snapshot: String,
    /// Range of the block's content lines (0-based, end exclusive).
    content: std::ops::Range<usize>,
}

/// The captures of the guide, or what is malformed about one.
fn captures(text: &str) -> Result<Vec<Capture>, String> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let l = lines[i].trim();
        let Some(inner) = l
            .strip_prefix("<!-- snapshot:")
            .and_then(|r| r.strip_suffix("-->"))
        else {
            i += 1;
            continue;
        };
        let snapshot = inner.trim().to_string();
        let at = i + 1;
        let open = lines
            .get(i + 1)
            .map(|l| l.trim_end())
            .filter(|l| *l == "```text" || *l == "```");
        if open.is_none() {
            return Err(format!(
                "{GUIDE}:{at}: the snapshot comment for {snapshot} must be followed at once by \
                 a ```text block holding the capture"
            ));
        }
        let start = i + 2;
        let end = (start..lines.len())
            .find(|&k| lines[k].trim_end() == "```")
            .ok_or_else(|| format!("{GUIDE}:{at}: the capture of {snapshot} is not closed"))?;
        out.push(Capture {
            line: at,
            snapshot,
            content: start..end,
        });
        i = end + 1;
    }
    Ok(out)
}

/// The screen text of an insta snapshot file: everything after its `---` header.
fn screen_text(snapshot: &str) -> Result<String, String> {
    let rel = Path::new(snapshot);
    let under_snapshots = rel.starts_with("tests/snapshots")
        && rel.extension().is_some_and(|x| x == "snap")
        && rel.components().all(|c| matches!(c, Component::Normal(_)));
    if !under_snapshots {
        return Err(format!(
            "names `{snapshot}`; a capture must name a snapshot file, \
             tests/snapshots/NAME.snap"
        ));
    }
    let path = root().join(rel);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        format!(
            "names {snapshot}, which cannot be read ({e}): was the snapshot renamed or \
             removed? Point the capture at a current snapshot in tests/snapshots/ or remove it"
        )
    })?;
    let mut lines = text.lines();
    if lines.next() != Some("---") {
        return Err(format!(
            "{snapshot} does not start with insta's `---` header"
        ));
    }
    if !lines.by_ref().any(|l| l == "---") {
        return Err(format!("{snapshot} has no end to its `---` header"));
    }
    Ok(lines
        .collect::<Vec<_>>()
        .join("\n")
        .trim_end_matches('\n')
        .to_string())
}

/// How to bring a stale capture back in line.
fn refresh_hint(snapshot: &str) -> String {
    format!(
        "refresh it: replace the block's lines with the lines after the second `---` of \
         {snapshot}, or run `{UPDATE_VAR}=1 cargo test --release --test docs` to rewrite every \
         capture of {GUIDE} from the current snapshots (then review the diff)"
    )
}

#[test]
fn operator_guide_captures_are_the_current_snapshots() {
    let text = read(Path::new(GUIDE));
    let caps = captures(&text).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        !caps.is_empty(),
        "{GUIDE} holds no `<!-- snapshot: ... -->` capture: the check has nothing to check"
    );
    let lines: Vec<&str> = text.lines().collect();
    let update = std::env::var_os(UPDATE_VAR).is_some_and(|v| !v.is_empty());
    // Captures whose snapshot cannot be used, and captures that differ from theirs.
    let mut broken = Vec::new();
    let mut stale = Vec::new();
    let mut refreshed: Vec<String> = Vec::new();
    let mut copied_to = 0;
    for cap in &caps {
        let screen = match screen_text(&cap.snapshot) {
            Ok(s) => s,
            Err(e) => {
                broken.push(format!("{GUIDE}:{}: the capture {e}", cap.line));
                continue;
            }
        };
        let guide: Vec<&str> = lines[cap.content.clone()].to_vec();
        let snap: Vec<&str> = screen.lines().collect();
        if guide != snap {
            let k = (0..guide.len().max(snap.len()))
                .find(|&k| guide.get(k) != snap.get(k))
                .expect("the captures differ somewhere");
            let at = |v: &[&str]| v.get(k).map_or("(nothing)".to_string(), |l| l.to_string());
            stale.push(format!(
                "{GUIDE}:{}: the capture of {} is not the current snapshot; first difference \
                 at its line {}:\n    guide:    {}\n    snapshot: {}\n  {}",
                cap.line,
                cap.snapshot,
                k + 1,
                at(&guide),
                at(&snap),
                refresh_hint(&cap.snapshot)
            ));
        }
        refreshed.extend(
            lines[copied_to..cap.content.start]
                .iter()
                .map(|l| l.to_string()),
        );
        refreshed.extend(snap.iter().map(|l| l.to_string()));
        copied_to = cap.content.end;
    }
    assert!(broken.is_empty(), "{}", broken.join("\n"));
    if update {
        refreshed.extend(lines[copied_to..].iter().map(|l| l.to_string()));
        let mut new = refreshed.join("\n");
        new.push('\n');
        if new != text {
            std::fs::write(root().join(GUIDE), new).expect("rewrite the guide");
            eprintln!(
                "{UPDATE_VAR}: rewrote {} capture(s) of {GUIDE}",
                stale.len()
            );
        }
        return;
    }
    assert!(stale.is_empty(), "{}", stale.join("\n"));
}
