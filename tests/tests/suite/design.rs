//! `docs/design.md` against the code: the layer table names every workspace crate with exactly
//! its gnrel dependencies, and the products table states every schema and format version the
//! code writes.
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The gnrel crates a Cargo.toml depends on (normal dependencies), by their short names.
fn gnrel_dependencies(manifest: &str) -> BTreeSet<String> {
    let text = read(manifest);
    let mut deps = BTreeSet::new();
    let mut in_deps = false;
    for line in text.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            in_deps = line == "[dependencies]";
            continue;
        }
        if in_deps && let Some(name) = line.strip_prefix("gnrel-") {
            let name = name.split(|c: char| !(c.is_ascii_alphanumeric() || c == '-')).next().unwrap_or_default();
            deps.insert(name.to_owned());
        }
    }
    deps
}

#[test]
fn the_layer_table_is_the_workspace() {
    let design = read("docs/design.md");
    let start = design.find("layer 5").expect("the layer table");
    let table = &design[start..design[start..].find("```").map_or(design.len(), |e| start + e)];
    let mut listed: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in table.lines() {
        // `layer N   CRATE   DEPS, …` (a continuation row has no `layer N`); layer 0 lists its
        // crates, which depend on no other.
        let (layer, rest) = match line.strip_prefix("layer ") {
            Some(r) => (r.get(..1), r.get(1..).unwrap_or_default()),
            None => (None, line),
        };
        let words: Vec<&str> = rest.split_whitespace().filter(|w| !w.starts_with('(') && !w.ends_with(')')).collect();
        match (layer, words.split_first()) {
            (Some("0"), _) => words.iter().for_each(|w| {
                listed.insert((*w).to_owned(), BTreeSet::new());
            }),
            (_, Some((&"gnrel", _))) | (_, None) => {}
            (_, Some((name, deps))) => {
                listed.insert((*name).to_owned(), deps.iter().map(|w| w.trim_end_matches(',').to_owned()).collect());
            }
        }
    }
    // Every library crate of the workspace, with its gnrel dependencies.
    let libraries = ["runtime", "reference", "files", "plot", "models", "exporter", "trainer", "render", "analysis"];
    let listed_names: BTreeSet<&str> = listed.keys().map(String::as_str).collect();
    assert_eq!(listed_names, libraries.into_iter().collect(), "the layer table's crates");
    for lib in libraries {
        let actual = gnrel_dependencies(&format!("{lib}/Cargo.toml"));
        assert_eq!(
            listed[lib], actual,
            "docs/design.md lists {lib}'s gnrel dependencies as {:?}; its Cargo.toml has {actual:?}",
            listed[lib]
        );
    }
    // The CLI uses every library.
    let cli = gnrel_dependencies("Cargo.toml");
    for lib in libraries.iter().filter(|l| !["reference", "files", "plot"].contains(l)) {
        assert!(cli.contains(*lib), "the CLI depends on {lib}");
    }
}

/// The number after `schema ` (or `format `) in the products table's row of `file`.
fn stated(design: &str, file: &str, word: &str) -> u32 {
    let row = design.lines().find(|l| l.starts_with(&format!("| {file} "))).unwrap_or_else(|| panic!("no row {file}"));
    let rest = [format!("({word} "), format!("; {word} ")]
        .iter()
        .find_map(|p| row.find(p.as_str()).map(|at| &row[at + p.len()..]))
        .unwrap_or_else(|| panic!("{file}: no {word} version"));
    rest.split(|c: char| !c.is_ascii_digit()).next().and_then(|n| n.parse().ok()).unwrap_or_else(|| panic!("{file}: {rest}"))
}

#[test]
fn the_products_table_states_the_versions_the_code_writes() {
    let design = read("docs/design.md");
    let checks = [
        ("`.gnrl`", "format", u32::from(gnrel_runtime::blob::FORMAT_VERSION)),
        ("`NAME.json` (dump)", "schema", gnrel_exporter::manifest::JSON_SCHEMA_VERSION),
        ("`faults.json`", "schema", gnrel_analysis::faults::report::SCHEMA_VERSION),
        ("`explain.json`", "schema", gnrel_analysis::explain::SCHEMA_VERSION),
        ("study `report.json`", "schema", gnrel_analysis::study::SCHEMA_VERSION),
        ("`detect.json`", "schema", gnrel_analysis::detect::report::SCHEMA_VERSION),
        ("`compare.json`", "schema", gnrel_analysis::compare::SCHEMA_VERSION),
        ("sweep study `report.json`", "schema", gnrel_analysis::sweep_study::SCHEMA_VERSION),
        ("trace lines", "schema", gnrel_analysis::trace::TRACE_SCHEMA),
    ];
    for (file, word, code) in checks {
        assert_eq!(stated(&design, file, word), code, "docs/design.md's {file} row against the code");
    }
}

/// The binary stays flags, staging and printing: `src/` within the ceiling docs/design.md states.
#[test]
fn the_binary_stays_within_its_ceiling() {
    fn lines(dir: &Path) -> usize {
        std::fs::read_dir(dir)
            .expect("src")
            .map(|e| e.expect("entry").path())
            .map(|p| match p.is_dir() {
                true => lines(&p),
                false if p.extension().is_some_and(|e| e == "rs") => std::fs::read_to_string(&p).expect("read").lines().count(),
                false => 0,
            })
            .sum()
    }
    const CEILING: usize = 2_300;
    assert!(read("docs/design.md").contains("a ceiling of 2,300"), "docs/design.md states the ceiling");
    let n = lines(&root().join("src"));
    assert!(n <= CEILING, "src/ has {n} lines, over the {CEILING} of docs/design.md: move analysis into the libraries");
}
