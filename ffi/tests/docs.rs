//! docs/c-api.md stays true to the code:
//! - its copy of the example is `ffi/examples/plan.c`, verbatim (`DRCC_BLESS=1` rewrites it);
//! - its API reference table lists every function of `include/drcc.h`, and its status table
//!   every `DRCC_ERR_*` code, with the header's value.

use std::path::{Path, PathBuf};

const BEGIN: &str = "<!-- begin ffi/examples/plan.c -->\n```c\n";
const END: &str = "```\n<!-- end ffi/examples/plan.c -->";

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn read(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

#[test]
fn the_doc_example_is_plan_c() {
    let doc = read("docs/c-api.md");
    let example = read("ffi/examples/plan.c");
    let start = doc.find(BEGIN).expect("docs/c-api.md: begin marker") + BEGIN.len();
    let len = doc[start..].find(END).expect("docs/c-api.md: end marker");
    if std::env::var_os("DRCC_BLESS").is_some_and(|v| v == "1") {
        let new = format!("{}{example}{}", &doc[..start], &doc[start + len..]);
        std::fs::write(root().join("docs/c-api.md"), new).expect("write docs/c-api.md");
        return;
    }
    assert!(
        doc[start..start + len] == example,
        "docs/c-api.md's copy of ffi/examples/plan.c differs from the file: rerun with \
         DRCC_BLESS=1 cargo test -p drcc-ffi --test docs"
    );
}

#[test]
fn the_reference_tables_cover_the_header() {
    let doc = read("docs/c-api.md");
    let header = read("ffi/include/drcc.h");
    let mut functions = 0;
    for line in header
        .lines()
        .filter(|l| !l.starts_with("//") && l.contains("drcc_"))
    {
        let Some(open) = line.find('(') else { continue };
        let name = line[..open].rsplit([' ', '*']).next().unwrap_or_default();
        if name.starts_with("drcc_") {
            functions += 1;
            assert!(
                doc.contains(&format!("| `{name}(")),
                "docs/c-api.md: {name} is missing from the API reference table"
            );
        }
    }
    assert!(
        functions >= 20,
        "only {functions} functions found in the header"
    );
    let mut codes = 0;
    for line in header.lines() {
        if let Some(rest) = line.strip_prefix("#define DRCC_ERR_") {
            let (name, value) = rest.split_once(' ').expect("#define NAME VALUE");
            codes += 1;
            assert!(
                doc.contains(&format!("| `DRCC_ERR_{name}` | {value} |")),
                "docs/c-api.md: DRCC_ERR_{name} = {value} is missing from the status table"
            );
        }
    }
    assert!(codes >= 13, "only {codes} error codes found in the header");
}
