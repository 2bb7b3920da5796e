//! The module layout shows the architecture: stages flow one way, and no module may import from a
//! stage that comes after its own.
//!
//! This test reads `src/` with `std::fs`, finds every module path that non-test code names —
//! `crate::a::b`, each branch of a `use crate::{a::b, c}` tree, and `super::`/`self::` paths
//! resolved against the file's own module — and fails, listing the offenders, if a path belongs
//! to a later stage than the file that names it. It skips comments, string literals,
//! `#[cfg(test)]` items, files named `tests.rs`, the `testing` module and `lib.rs`. (`super::`
//! inside an inline non-test `mod` is resolved as if at file level; there is none today.)

use std::collections::{BTreeSet, HashMap};
use std::fs;
use std::path::{Path, PathBuf};

/// The stages, in pipeline order: a module may import from its own stage and from earlier ones.
/// Entries are module paths; a path belongs to the stage of its longest listed prefix, so
/// `scene::description` is in "scene model" while `scene` itself, and so `scene::load` and the
/// re-exports of `scene/mod.rs`, are in "scene files". Every top-level module of the crate must
/// be listed here or in [`SEES_EVERYTHING`].
const STAGES: &[(&str, &[&str])] = &[
    // Shared basics: plain types, maths and the ray caster, which every stage may use.
    (
        "basics",
        &[
            "error",
            "color",
            "enums",
            "geometry",
            "photometry",
            "ray",
            "options",
            "output",
            "memory",
        ],
    ),
    // The scene stage, in three steps: the editable model; the importers, which build pieces of
    // it; the scene files, which read the model and call the importers.
    (
        "scene model",
        &["scene::description", "scene::primitives", "scene::validate"],
    ),
    ("import", &["import"]),
    ("scene files", &["scene"]),
    // World polygons, materials and lights, with the ray caster built.
    ("prepared", &["prepared"]),
    ("mesh", &["mesh"]),
    ("form factors", &["form_factor"]),
    ("solve", &["solve"]),
    ("render/export", &["render", "export", "grid", "compare"]),
];

/// Modules that put the stages together and so may see every one of them (`lib.rs`, which
/// declares and re-exports the modules, is skipped too).
const SEES_EVERYTHING: &[&str] = &["pipeline", "session", "gallery", "testing", "validate"];

/// Names re-exported at the crate root (`crate::Rgb`) and the module that defines them.
const ROOT_REEXPORTS: &[(&str, &str)] = &[
    ("Rgb", "color"),
    ("Location", "error"),
    ("SceneError", "error"),
    ("SolveError", "error"),
    ("FormFactorMethod", "enums"),
    ("Meshing", "enums"),
    ("RenderMode", "enums"),
    ("Shading", "enums"),
    ("Solver", "enums"),
    ("VertexRadiosity", "enums"),
    ("SceneDescription", "scene"),
    ("load_file", "scene"),
    ("PreparedScene", "prepared"),
    ("Camera", "prepared"),
    ("Mesh", "mesh"),
    ("MeshSettings", "mesh"),
    ("Solution", "solve"),
    ("SolveSettings", "solve"),
    ("Exposure", "render"),
    ("LinearImage", "render"),
    ("ShadingSettings", "render"),
    ("ToneMap", "render"),
    ("ImageSettings", "pipeline"),
    ("RenderError", "pipeline"),
    ("StageSettings", "pipeline"),
    ("CancelToken", "session"),
    ("Event", "session"),
    ("Session", "session"),
    ("Snapshot", "session"),
    ("Status", "session"),
    ("Error", "session"),
];

/// Backward arrows that are known and pending a fix elsewhere: (file under `src/`, the module
/// path it may import, why it is still here). An entry whose arrow is gone fails the test too, so
/// the list only shrinks.
const ALLOWED: &[(&str, &str, &str)] = &[];

/// The stage of a module path: that of its longest prefix in [`STAGES`]; `STAGES.len()` for
/// the modules that see everything.
fn stage_of(path: &[String]) -> Option<usize> {
    let first = path.first()?;
    if SEES_EVERYTHING.contains(&first.as_str()) {
        return Some(STAGES.len());
    }
    let mut best: Option<(usize, usize)> = None;
    for (stage, (_, modules)) in STAGES.iter().enumerate() {
        for module in *modules {
            let listed: Vec<&str> = module.split("::").collect();
            let matches = listed.len() <= path.len() && listed.iter().zip(path).all(|(a, b)| a == b);
            if matches && best.is_none_or(|(len, _)| listed.len() > len) {
                best = Some((listed.len(), stage));
            }
        }
    }
    best.map(|(_, stage)| stage)
}

fn stage_name(stage: usize) -> &'static str {
    STAGES.get(stage).map_or("top", |(name, _)| name)
}

/// The source with comments, string and character literals blanked to spaces (line breaks kept,
/// so line numbers still match).
fn strip(source: &str) -> String {
    let chars: Vec<char> = source.chars().collect();
    let mut out = String::with_capacity(source.len());
    let blank = |out: &mut String, c: char| out.push(if c == '\n' { '\n' } else { ' ' });
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    blank(&mut out, chars[i]);
                    i += 1;
                }
            }
        } else if (c == 'r' || c == 'b') && !prev_is_ident(&chars, i) && raw_string_start(&chars, i).is_some() {
            let (hashes, body) = raw_string_start(&chars, i).unwrap();
            for _ in i..body {
                out.push(' ');
            }
            i = body;
            while i < chars.len() {
                if chars[i] == '"' && (1..=hashes).all(|k| chars.get(i + k) == Some(&'#')) {
                    for _ in 0..=hashes {
                        out.push(' ');
                    }
                    i += hashes + 1;
                    break;
                }
                blank(&mut out, chars[i]);
                i += 1;
            }
        } else if c == '"' {
            out.push(' ');
            i += 1;
            while i < chars.len() && chars[i] != '"' {
                if chars[i] == '\\' {
                    blank(&mut out, chars[i]);
                    i += 1;
                }
                if i < chars.len() {
                    blank(&mut out, chars[i]);
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c == '\'' {
            // A character literal ('x', '\n', '\u{..}') or a lifetime ('a).
            let end = if next == Some('\\') {
                (i + 2..chars.len()).find(|&k| chars[k] == '\'')
            } else if chars.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(end) => {
                    for _ in i..=end {
                        out.push(' ');
                    }
                    i = end + 1;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn prev_is_ident(chars: &[char], i: usize) -> bool {
    i > 0 && is_ident(chars[i - 1])
}

/// If a raw string (`r"`, `r#"`, `br#"`) starts at `i`: its number of `#` and where its body begins.
fn raw_string_start(chars: &[char], i: usize) -> Option<(usize, usize)> {
    let mut k = i;
    if chars.get(k) == Some(&'b') {
        k += 1;
    }
    if chars.get(k) != Some(&'r') {
        return None;
    }
    k += 1;
    let mut hashes = 0;
    while chars.get(k) == Some(&'#') {
        hashes += 1;
        k += 1;
    }
    (chars.get(k) == Some(&'"')).then_some((hashes, k + 1))
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Blanks every item carrying `#[cfg(test)]` (a `mod tests { … }`, a `use`, a function).
fn drop_test_items(code: &str) -> String {
    let mut chars: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        if chars[i] == '#' && chars.get(i + 1) == Some(&'[') {
            let close = matching(&chars, i + 1, '[', ']');
            let attr: String = chars[i + 2..close].iter().filter(|c| !c.is_whitespace()).collect();
            if attr == "cfg(test)" {
                // The item ends at the first `;` or at the brace that closes its first `{`.
                let mut k = close + 1;
                let end = loop {
                    match chars.get(k) {
                        None => break chars.len() - 1,
                        Some(';') => break k,
                        Some('{') => break matching(&chars, k, '{', '}'),
                        Some('[') => k = matching(&chars, k, '[', ']') + 1,
                        Some(_) => k += 1,
                    }
                };
                for c in &mut chars[i..=end] {
                    if *c != '\n' {
                        *c = ' ';
                    }
                }
                i = end + 1;
                continue;
            }
        }
        i += 1;
    }
    chars.into_iter().collect()
}

/// The index of the bracket that closes the one at `open`.
fn matching(chars: &[char], open: usize, left: char, right: char) -> usize {
    let mut depth = 0;
    for (k, &c) in chars.iter().enumerate().skip(open) {
        if c == left {
            depth += 1;
        } else if c == right {
            depth -= 1;
            if depth == 0 {
                return k;
            }
        }
    }
    chars.len() - 1
}

/// Every module path that `code` names through `crate::`, `super::` or `self::`, with its line
/// number: `use crate::{a::b, c::{d, e}}` gives `a::b`, `c::d` and `c::e`. `super` and `self`
/// are resolved against `module`, the path of the file's own module.
fn named_paths(code: &str, module: &[String]) -> Vec<(usize, Vec<String>)> {
    let chars: Vec<char> = code.chars().collect();
    let mut found = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        if !is_ident(chars[i]) || prev_is_ident(&chars, i) {
            i += 1;
            continue;
        }
        let (word, end) = ident_at(&chars, i);
        let after_path_separator = {
            let mut k = i;
            while k > 0 && chars[k - 1].is_whitespace() {
                k -= 1;
            }
            k >= 2 && chars[k - 1] == ':' && chars[k - 2] == ':'
        };
        if matches!(word.as_str(), "crate" | "super" | "self") && !after_path_separator && is_separator(&chars, end) {
            let line = chars[..i].iter().filter(|&&c| c == '\n').count() + 1;
            let mut paths = Vec::new();
            use_tree(&chars, i, Vec::new(), &mut paths);
            for mut path in paths {
                // Resolve the path's start: `crate` is the root, `self` and `super` are relative.
                let mut resolved: Vec<String> = match path[0].as_str() {
                    "crate" => Vec::new(),
                    _ => module.to_vec(),
                };
                let mut rest = path.drain(..).peekable();
                if rest.peek().is_some_and(|w| w == "crate" || w == "self") {
                    rest.next();
                }
                while rest.peek().is_some_and(|w| w == "super") {
                    rest.next();
                    resolved.pop();
                }
                resolved.extend(rest.filter(|w| w != "self"));
                found.push((line, resolved));
            }
        }
        i = end;
    }
    found
}

fn ident_at(chars: &[char], k: usize) -> (String, usize) {
    let mut e = k;
    while e < chars.len() && is_ident(chars[e]) {
        e += 1;
    }
    (chars[k..e].iter().collect(), e)
}

fn skip_ws(chars: &[char], mut k: usize) -> usize {
    while k < chars.len() && chars[k].is_whitespace() {
        k += 1;
    }
    k
}

/// Whether `::` follows at `k` (after whitespace).
fn is_separator(chars: &[char], k: usize) -> bool {
    let k = skip_ws(chars, k);
    chars.get(k) == Some(&':') && chars.get(k + 1) == Some(&':')
}

/// Parses the path (or use tree) at `k` below `prefix`, pushing each full path to `out`.
fn use_tree(chars: &[char], k: usize, mut prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    let k = skip_ws(chars, k);
    match chars.get(k) {
        Some('{') => {
            let close = matching(chars, k, '{', '}');
            let mut depth = 0;
            let mut entry_start = Some(k + 1);
            for j in k + 1..close {
                match chars[j] {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => entry_start = Some(j + 1),
                    c if depth == 0 && !c.is_whitespace() => {
                        if let Some(start) = entry_start.take() {
                            use_tree(chars, start, prefix.clone(), out);
                        }
                    }
                    _ => {}
                }
            }
        }
        Some(&c) if is_ident(c) => {
            let (word, end) = ident_at(chars, k);
            prefix.push(word);
            if is_separator(chars, end) {
                let next = skip_ws(chars, end) + 2;
                use_tree(chars, next, prefix, out);
            } else {
                out.push(prefix);
            }
        }
        _ => {
            if !prefix.is_empty() {
                out.push(prefix);
            }
        }
    }
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The module path of a file under `src/`: `solve/hierarchical/link.rs` → `solve::hierarchical::link`,
/// `mesh/mod.rs` → `mesh`, `lib.rs` → the root.
fn module_of(relative: &str) -> Vec<String> {
    let mut path: Vec<String> = relative
        .split('/')
        .map(|s| s.trim_end_matches(".rs").to_string())
        .collect();
    if path.last().is_some_and(|l| l == "mod" || l == "lib") {
        path.pop();
    }
    path
}

struct Arrow {
    file: String,
    line: usize,
    /// The imported module path, as far as it names modules of the crate.
    target: Vec<String>,
    from: usize,
    to: usize,
}

/// Every backward arrow in `src/`, and the paths the stage table cannot place.
fn backward_arrows(src: &Path) -> (Vec<Arrow>, Vec<String>) {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files.sort();
    let reexports: HashMap<&str, &str> = ROOT_REEXPORTS.iter().copied().collect();
    let mut arrows = Vec::new();
    let mut problems = Vec::new();
    for path in files {
        let relative = path.strip_prefix(src).unwrap().to_string_lossy().replace('\\', "/");
        let module = module_of(&relative);
        if module.is_empty() || module[0] == "testing" || path.file_name().is_some_and(|n| n == "tests.rs") {
            continue;
        }
        let Some(own) = stage_of(&module) else {
            problems.push(format!(
                "src/{relative}: module `{}` is in no stage of STAGES",
                module[0]
            ));
            continue;
        };
        let code = drop_test_items(&strip(&fs::read_to_string(&path).unwrap()));
        for (line, mut target) in named_paths(&code, &module) {
            if let Some(defined_in) = target.first().and_then(|first| reexports.get(first.as_str())) {
                target[0] = defined_in.to_string();
            }
            match stage_of(&target) {
                Some(to) if to > own => arrows.push(Arrow {
                    file: relative.clone(),
                    line,
                    target,
                    from: own,
                    to,
                }),
                Some(_) => {}
                None => problems.push(format!(
                    "src/{relative}:{line}: `crate::{}` is in no stage of STAGES",
                    target.join("::")
                )),
            }
        }
    }
    (arrows, problems)
}

#[test]
fn no_module_imports_from_a_later_stage() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let (arrows, mut problems) = backward_arrows(&src);

    // Every module lib.rs declares has a stage.
    let lib = drop_test_items(&strip(&fs::read_to_string(src.join("lib.rs")).unwrap()));
    for line in lib.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        if let Some(at) = words.iter().position(|w| *w == "mod") {
            let name = words.get(at + 1).map_or("", |w| w.trim_end_matches(';'));
            if stage_of(&[name.to_string()]).is_none() {
                problems.push(format!("lib.rs declares `mod {name}`, which is in no stage of STAGES"));
            }
        }
    }

    let allowed = |arrow: &Arrow, file: &str, target: &str| {
        let target: Vec<&str> = target.split("::").collect();
        arrow.file == file
            && target.len() <= arrow.target.len()
            && target.iter().zip(&arrow.target).all(|(a, b)| a == b)
    };
    let mut used_allowances = BTreeSet::new();
    let mut offenders = Vec::new();
    for arrow in &arrows {
        match ALLOWED
            .iter()
            .position(|(file, target, _)| allowed(arrow, file, target))
        {
            Some(k) => {
                used_allowances.insert(k);
            }
            None => offenders.push(format!(
                "  src/{}:{} imports `crate::{}` (stage \"{}\") from stage \"{}\"",
                arrow.file,
                arrow.line,
                arrow.target.join("::"),
                stage_name(arrow.to),
                stage_name(arrow.from),
            )),
        }
    }
    for (k, (file, target, why)) in ALLOWED.iter().enumerate() {
        if !used_allowances.contains(&k) {
            problems.push(format!(
                "ALLOWED lists src/{file} → crate::{target} ({why}), but that arrow is gone: remove the entry"
            ));
        }
    }

    let order: Vec<String> = STAGES
        .iter()
        .map(|(name, modules)| format!("{name} ({})", modules.join(", ")))
        .collect();
    assert!(
        offenders.is_empty() && problems.is_empty(),
        "the stages run {}, then {}; a module may import only from its own stage or an earlier one.\n\
         backward imports:\n{}\nother problems:\n  {}",
        order.join(" → "),
        SEES_EVERYTHING.join(", "),
        if offenders.is_empty() {
            "  none".to_string()
        } else {
            offenders.join("\n")
        },
        if problems.is_empty() {
            "none".to_string()
        } else {
            problems.join("\n  ")
        },
    );
}

#[test]
fn the_scanner_sees_paths_and_skips_tests_and_comments() {
    let source = r##"
use crate::{color::Rgb, mesh::{Mesh, uniform::{self, UniformSettings}}, render};
use super::super::solve::Solution;
// use crate::solve::Solution;
/// [`crate::export`]
fn f() -> &'static str { let c = '{'; let s = "crate::grid"; let r = r#"crate::gallery"#; crate::form_factor::x(); s }
#[cfg(test)]
mod tests {
    use crate::pipeline;
}
#[cfg(test)]
use crate::testing;
pub(crate) fn g() { $crate::scene::y!(); self::inner::h() }
"##;
    let module = ["a".to_string(), "b".to_string()];
    let paths: Vec<String> = named_paths(&drop_test_items(&strip(source)), &module)
        .into_iter()
        .map(|(_, path)| path.join("::"))
        .collect();
    assert_eq!(
        paths,
        [
            "color::Rgb",
            "mesh::Mesh",
            "mesh::uniform",
            "mesh::uniform::UniformSettings",
            "render",
            "solve::Solution",
            "form_factor::x",
            "scene::y",
            "a::b::inner::h",
        ]
    );
    let stage = |path: &str| stage_of(&path.split("::").map(String::from).collect::<Vec<_>>());
    assert!(stage("scene::description::Shape") < stage("import::Limits"));
    assert!(stage("import::Limits") < stage("scene::Shape"));
    assert_eq!(stage("pipeline"), Some(STAGES.len()));
    assert_eq!(
        module_of("solve/hierarchical/link.rs"),
        ["solve", "hierarchical", "link"]
    );
    assert_eq!(module_of("mesh/mod.rs"), ["mesh"]);
}
