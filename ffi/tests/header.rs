//! The checked-in header `include/drcc.h` is what cbindgen generates from the crate's sources.
//!
//! `DRCC_BLESS=1 cargo test -p drcc-ffi --test header` rewrites it.

use std::path::Path;

#[test]
fn header_is_up_to_date() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut builder = cbindgen::Builder::new().with_config(config);
    for file in ["lib.rs", "config.rs", "status.rs"] {
        builder = builder.with_src(dir.join("src").join(file));
    }
    let mut generated = Vec::new();
    builder.generate().expect("cbindgen").write(&mut generated);
    let generated = String::from_utf8(generated).expect("UTF-8 header");
    let path = dir.join("include/drcc.h");
    if std::env::var_os("DRCC_BLESS").is_some_and(|v| v == "1") {
        std::fs::write(&path, &generated).expect("write include/drcc.h");
        return;
    }
    let current = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        current == generated,
        "ffi/include/drcc.h is not what cbindgen generates from ffi/src: rerun with \
         DRCC_BLESS=1 cargo test -p drcc-ffi --test header and commit it"
    );
}
