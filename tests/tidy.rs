//! The invariants of docs/ARCHITECTURE.md, enforced (as rust-analyzer's `tidy.rs`):
//! each test reads the source tree and fails with the file and line that breaks one.
//!
//! - identify depends on no other Bellows crate;
//! - the recording and log crates know nothing of acquisition (no socketcan, no
//!   WebSocket, no daq), and the crates that only read recordings do not depend on daq;
//! - the `socketcan` crate is used in `daq/src/source/socketcan.rs` only;
//! - polars is used in the `export` crate only;
//! - no topic prefix, event kind or metadata key of the recording layout is spelt out as
//!   a string literal outside `daq/recording/src/layout/` (test code may: it checks the
//!   format);
//! - libraries never draw: no `print!` or `eprint!` outside the binary and tests;
//! - every source file opens with its `//!` line.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file of the project (not build output, not the fuzz corpus).
fn rust_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for e in entries.flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            if p.is_dir() {
                if !matches!(
                    name.as_str(),
                    "target" | ".git" | ".cache" | ".venv" | "corpus" | "artifacts" | "node_modules"
                ) {
                    walk(&p, out);
                }
            } else if name.ends_with(".rs") {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(&root(), &mut out);
    out.sort();
    assert!(out.len() > 50, "the walk found {} files: is the root right?", out.len());
    out
}

fn rel(p: &Path) -> String {
    p.strip_prefix(root()).unwrap_or(p).display().to_string()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The code before the file's unit-test module, where the rules apply.
fn non_test_code(text: &str) -> &str {
    let at =
        ["#[cfg(test)]\nmod tests", "#[cfg(test)]\npub(crate) mod tests"].iter().filter_map(|m| text.find(m)).min();
    at.map_or(text, |i| &text[..i])
}

/// (line, text) of every string literal outside comments.
fn string_literals(code: &str) -> Vec<(usize, String)> {
    let b = code.as_bytes();
    let (mut out, mut i, mut line) = (Vec::new(), 0, 1);
    while i < b.len() {
        match b[i] {
            b'\n' => line += 1,
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            // A char literal ('"', '\'', '\n'); a lifetime has no closing quote.
            b'\'' if b.get(i + 2) == Some(&b'\'') => i += 2,
            b'\'' if b.get(i + 1) == Some(&b'\\') => {
                i += 2;
                while i < b.len() && b[i] != b'\'' {
                    i += 1;
                }
            }
            b'"' => {
                let (start, at) = (i + 1, line);
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    if b[i] == b'\\' {
                        i += 1;
                    }
                    if b.get(i) == Some(&b'\n') {
                        line += 1;
                    }
                    i += 1;
                }
                out.push((at, String::from_utf8_lossy(&b[start..i.min(b.len())]).into_owned()));
            }
            _ => {}
        }
        i += 1;
    }
    out
}

/// The `[dependencies]` keys of a manifest.
fn dependencies(manifest: &Path) -> Vec<(String, toml::Value)> {
    let doc: toml::Table = toml::from_str(&read(manifest)).unwrap_or_else(|e| panic!("{}: {e}", manifest.display()));
    doc.get("dependencies")
        .and_then(|d| d.as_table())
        .map(|t| t.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
        .unwrap_or_default()
}

/// The workspace's crates (the root is the binary).
const MANIFESTS: [&str; 10] = [
    "Cargo.toml",
    "daq",
    "daq/recording",
    "daq/canlog",
    "identify",
    "validate",
    "datasets",
    "export",
    "demo",
    "python",
];

/// Every manifest of the workspace but `home` that depends on `dep`, as messages.
fn manifests_depending_on(dep: &str, home: &str) -> Vec<String> {
    let manifests = MANIFESTS.map(|c| match c {
        "Cargo.toml" => c.to_string(),
        _ => format!("{c}/Cargo.toml"),
    });
    manifests
        .iter()
        .filter(|m| m.as_str() != home && dependencies(&root().join(m)).iter().any(|(k, _)| k == dep))
        .map(|m| format!("{m} depends on {dep}"))
        .collect()
}

#[test]
fn identify_depends_on_no_other_bellows_crate() {
    let ours = ["daq", "recording", "canlog", "validate", "datasets", "export", "demo", "bellows"];
    for (name, spec) in dependencies(&root().join("identify/Cargo.toml")) {
        let by_path = spec.get("path").is_some();
        assert!(
            !ours.contains(&name.as_str()) && !name.starts_with("bellows") && !by_path,
            "identify/Cargo.toml depends on `{name}`: identify is pure numerics (docs/ARCHITECTURE.md)"
        );
    }
}

/// The recording crate knows the format and nothing of threads of acquisition,
/// sockets or CAN interfaces, and the log crate likewise; the crates that only read
/// recordings (export, validate, datasets, the Python package) depend on them, not on
/// daq.
#[test]
fn reading_recordings_needs_no_acquisition() {
    let mut bad = Vec::new();
    for (manifest, banned) in [
        ("daq/recording/Cargo.toml", &["daq", "canlog", "socketcan", "tungstenite", "signal-hook"][..]),
        ("daq/canlog/Cargo.toml", &["daq", "socketcan", "tungstenite", "signal-hook"][..]),
        ("export/Cargo.toml", &["daq", "socketcan", "tungstenite"][..]),
        ("validate/Cargo.toml", &["daq", "socketcan", "tungstenite"][..]),
        ("datasets/Cargo.toml", &["daq", "socketcan", "tungstenite"][..]),
        ("python/Cargo.toml", &["daq", "socketcan", "tungstenite", "demo"][..]),
    ] {
        for (dep, _) in dependencies(&root().join(manifest)) {
            if banned.contains(&dep.as_str()) {
                bad.push(format!("{manifest} depends on {dep}"));
            }
        }
    }
    assert!(bad.is_empty(), "reading a recording would pull in acquisition:\n{}", bad.join("\n"));
}

/// The libraries' `clap` features (ValueEnum on their closed sets of choices) are
/// for the command line: only the binary turns them on.
#[test]
fn only_the_binary_turns_on_clap() {
    let mut bad = Vec::new();
    for m in MANIFESTS.iter().filter(|m| **m != "Cargo.toml") {
        let manifest = format!("{m}/Cargo.toml");
        for (dep, spec) in dependencies(&root().join(&manifest)) {
            let features = spec.get("features").and_then(|f| f.as_array()).cloned().unwrap_or_default();
            if features.iter().any(|f| f.as_str() == Some("clap")) {
                bad.push(format!("{manifest}: {dep} with its clap feature"));
            }
        }
    }
    assert!(bad.is_empty(), "a library turns on clap (the binary does, for the CLI):\n{}", bad.join("\n"));
}

/// Each analysis's options and defaults are declared once (`validate::options`): the
/// Python package passes them through as keyword arguments and gives none a default
/// of its own. Checked for the options whose names carry a unit or a second word (a
/// bare `unit` or `model` may be the wrapper's own argument), and for the default
/// signal names.
#[test]
fn python_gives_no_option_a_default_of_its_own() {
    let mut bad = Vec::new();
    let dir = root().join("python/bellows");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("python/bellows")
        .map(|e| e.expect("an entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "py"))
        .collect();
    files.sort();
    for analysis in validate::options::ANALYSES {
        for (name, value) in validate::options::defaults(analysis).expect("an analysis with options") {
            for f in &files {
                for (i, line) in read(f).lines().enumerate() {
                    let l = line.trim_start();
                    let param = name.contains('_')
                        && l.strip_prefix(name.as_str()).is_some_and(|rest| {
                            let rest = rest.trim_start();
                            (rest.starts_with(':') || rest.starts_with('=')) && rest.contains('=')
                        });
                    let text = value.as_str().is_some_and(|v| v.contains('_') && l.contains(&format!("\"{v}\"")));
                    if param || text {
                        bad.push(format!("{}:{}: {analysis}'s `{name}`: {}", rel(f), i + 1, l));
                    }
                }
            }
        }
    }
    assert!(
        bad.is_empty(),
        "an option's default written again in Python (validate::options has it):\n{}",
        bad.join("\n")
    );
}

/// Libraries report through return values and callbacks; only the binary prints.
#[test]
fn libraries_never_print() {
    let mut bad = Vec::new();
    for f in rust_files() {
        let r = rel(&f);
        let library = ["daq/", "identify/src", "validate/src", "datasets/src", "export/src", "demo/src", "python/src"]
            .iter()
            .any(|p| r.starts_with(p));
        if !library {
            continue;
        }
        for (n, line) in non_test_code(&read(&f)).lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            if ["println!", "eprintln!", "print!(", "eprint!("].iter().any(|m| code.contains(m)) {
                bad.push(format!("{r}:{}: {}", n + 1, line.trim()));
            }
        }
    }
    assert!(bad.is_empty(), "a library prints (return it, or report it through a callback):\n{}", bad.join("\n"));
}

#[test]
fn analysis_inputs_are_told_apart_in_one_place() {
    // export::input::FileKind::of is the one switch from a file's extension to what an
    // analysis reads (recording, table, MATLAB result); a second one drifts from it.
    let home = "export/src/input.rs";
    let mut bad = Vec::new();
    for f in rust_files() {
        let r = rel(&f);
        let analysis =
            ["validate/src", "export/src", "python/src", "demo/src", "src/"].iter().any(|p| r.starts_with(p));
        if !analysis || r == home {
            continue;
        }
        for (line, lit) in string_literals(non_test_code(&read(&f))) {
            if ["mcap", "csv", "parquet", "pq", "mat", "rsp", "drv", "tim", "rpc", "rpc3"].contains(&lit.as_str()) {
                let text = read(&f);
                let code = text.lines().nth(line - 1).unwrap_or("");
                if code.contains("extension") || code.contains("Some(\"") {
                    bad.push(format!("{r}:{line}: {}", code.trim()));
                }
            }
        }
    }
    assert!(
        bad.is_empty(),
        "a file kind told from its extension outside {home} (use FileKind::of):\n{}",
        bad.join("\n")
    );
}

#[test]
fn socketcan_stays_behind_its_source_module() {
    let allowed = "daq/src/source/socketcan.rs";
    let mut bad = Vec::new();
    for f in rust_files() {
        if rel(&f) == allowed || rel(&f) == "tests/tidy.rs" {
            continue;
        }
        for (n, line) in read(&f).lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            // The crate's path begins `socketcan::`; our module's is `...::socketcan::`.
            let mut from = 0;
            while let Some(i) = code[from..].find("socketcan::") {
                let at = from + i;
                let before = code[..at].chars().next_back();
                if !matches!(before, Some(':') | Some('_')) && !before.is_some_and(char::is_alphanumeric) {
                    bad.push(format!("{}:{}: {}", rel(&f), n + 1, line.trim()));
                }
                from = at + 1;
            }
        }
    }
    bad.extend(manifests_depending_on("socketcan", "daq/Cargo.toml"));
    assert!(bad.is_empty(), "the socketcan crate outside {allowed}:\n{}", bad.join("\n"));
}

#[test]
fn polars_stays_in_the_export_crate() {
    let mut bad = Vec::new();
    for f in rust_files() {
        let r = rel(&f);
        if r.starts_with("export/") || r == "tests/tidy.rs" {
            continue;
        }
        for (n, line) in read(&f).lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            if code.contains("polars::") || code.contains("use polars") {
                bad.push(format!("{r}:{}: {}", n + 1, line.trim()));
            }
        }
    }
    bad.extend(manifests_depending_on("polars", "export/Cargo.toml"));
    assert!(
        bad.is_empty(),
        "polars outside export/ (it is the slowest build; keep it to one crate):\n{}",
        bad.join("\n")
    );
}

/// The Python binding is thin: only `python/` knows PyO3, and it reads no file itself
/// (every read goes through the library crates, as the CLI's do).
#[test]
fn pyo3_stays_in_the_thin_python_crate() {
    let mut bad = Vec::new();
    for f in rust_files() {
        let r = rel(&f);
        let text = read(&f);
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            if r.starts_with("python/") {
                if code.contains("std::fs") || code.contains("File::open") || code.contains("mcap::") {
                    bad.push(format!("{r}:{}: {} (the binding reads through the library crates)", n + 1, line.trim()));
                }
            } else if r != "tests/tidy.rs" && (code.contains("pyo3::") || code.contains("use pyo3")) {
                bad.push(format!("{r}:{}: {}", n + 1, line.trim()));
            }
        }
    }
    bad.extend(manifests_depending_on("pyo3", "python/Cargo.toml"));
    // Nor does its Python half parse recordings: `_staged.py` copies objects' bytes to
    // local files and back, and the extension reads them.
    let pkg = root().join("python/bellows");
    for e in std::fs::read_dir(&pkg).expect("python/bellows").flatten() {
        let f = e.path();
        if f.extension().is_some_and(|x| x == "py") {
            for (n, line) in read(&f).lines().enumerate() {
                let code = line.split('#').next().unwrap_or("").trim_start();
                if code.starts_with("import mcap") || code.starts_with("from mcap") {
                    bad.push(format!("{}:{}: {} (recordings are read by the extension)", rel(&f), n + 1, line.trim()));
                }
            }
        }
    }
    assert!(bad.is_empty(), "PyO3 outside python/, or python/ doing the crates' work:\n{}", bad.join("\n"));
}

/// Literals that are a layout word by coincidence, each with why.
const NOT_LAYOUT: &[(&str, &str, &str)] = &[
    ("daq/src/source/socketcand.rs", "error", "the socketcand protocol's `< error ... >` message"),
    ("daq/canlog/src/csvlog.rs", "error", "a column of python-can's CSV log"),
    ("daq/canlog/src/asc.rs", "start", "ASC's `Start of measurement` line"),
    ("python/src/campaign.rs", "skipped", "a field of the campaign's progress event"),
    ("daq/src/control.rs", "error", "the control API's JSON reply field"),
    ("src/cli/report.rs", "error", "the control API's JSON reply field"),
    ("datasets/src/sim.rs", "rig", "the rig bus's name (mts_rig.dbc)"),
    ("demo/src/lib.rs", "rig", "the demo's folder of rig recordings"),
    ("identify/src/airspring_fit/physical.rs", "polytropic_n", "a fitted parameter's name"),
    ("src/cli/demo.rs", "polytropic_n", "the fitted parameter, as the fit names it"),
    ("src/cli/analyze.rs", "test", "a column header of the fit's text output"),
    ("src/cli/mod.rs", "config", "clap's id of the --config argument"),
    ("validate/src/model.rs", "config", "where a model setting came from, for the report"),
    ("daq/src/config.rs", "limit", "the name of the config's [[limit]] tables"),
    ("validate/src/options.rs", "start", "the --start flag of the analysis window"),
    ("validate/src/options.rs", "initial_height_m", "clap's id of the option --initial-height-m"),
];

#[test]
fn layout_words_are_spelt_only_in_the_recording_layout() {
    let kinds: Vec<&str> = recording::layout::EventKind::ALL.iter().map(|k| k.as_str()).collect();
    let keys = recording::layout::TestRun::KEYS;
    let mut bad = Vec::new();
    for f in rust_files() {
        let r = rel(&f);
        // The layout's home, and code that checks the format from outside (tests).
        if r.starts_with("daq/recording/src/layout/") || r.starts_with("tests/") || r.starts_with("fuzz/") {
            continue;
        }
        for (line, lit) in string_literals(non_test_code(&read(&f))) {
            let prefix = ["/can/", "/signals/", "/bellows/", "bellows.signals."].iter().find(|p| lit.contains(*p));
            let word = kinds.iter().chain(keys).find(|w| lit == **w);
            let allowed = NOT_LAYOUT.iter().any(|(file, w, _)| *file == r && lit == *w);
            if prefix.is_some() || (word.is_some() && !allowed) {
                bad.push(format!("{r}:{line}: \"{lit}\""));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "topic prefixes, event kinds and metadata keys belong to recording::layout (use Topic, EventKind, TestRun and \
         test_run::key):\n{}",
        bad.join("\n")
    );
}

#[test]
fn every_source_file_opens_with_its_doc_line() {
    let bad: Vec<String> =
        rust_files().into_iter().filter(|f| !read(f).trim_start().starts_with("//!")).map(|f| rel(&f)).collect();
    assert!(bad.is_empty(), "files without a `//!` line saying what they are:\n{}", bad.join("\n"));
}

/// The scanner the literal rule relies on sees literals and only literals.
#[test]
fn the_literal_scanner_skips_comments_and_chars() {
    let code = "let a = \"/can/x\"; // \"not this\"\nlet b = '\"'; let c = \"esc \\\" q\"; fn f<'a>() {}\n";
    let lits = string_literals(code);
    assert_eq!(lits, [(1, "/can/x".to_string()), (2, "esc \\\" q".to_string())]);
}
