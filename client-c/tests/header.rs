//! `include/sphaptic.h` is what cbindgen generates from the crate: a change
//! to the API that was not regenerated fails here, with the command that
//! regenerates it.

use std::path::Path;

#[test]
fn committed_header_matches_cbindgen_output() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).unwrap();
    let mut generated = vec![];
    cbindgen::Builder::new()
        .with_crate(crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen parses the crate")
        .write(&mut generated);
    let generated = String::from_utf8(generated).unwrap();
    let path = crate_dir.join("include/sphaptic.h");
    if std::env::var_os("SPHAPTIC_BLESS_HEADER").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "{} is not cbindgen's output for the crate; regenerate it with \
         `SPHAPTIC_BLESS_HEADER=1 cargo test -p sphaptic-client-c --test header`",
        path.display()
    );
}
