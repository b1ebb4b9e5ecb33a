//! The README's generated blocks: text between `<!-- NAME:begin -->` and `<!-- NAME:end -->`
//! lines is what a command produces; a test compares it and, with `INSCOAST_WRITE_README=1`
//! (what `cargo xtask readme` sets), rewrites it.

use model_description::replace_block;
use std::path::PathBuf;

/// The workspace README.
pub fn path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../README.md")
}

/// Checks the README's block `name` against `body`, or rewrites it when
/// `INSCOAST_WRITE_README=1`. Panics with the difference otherwise.
pub fn check_or_write(name: &str, body: &str) {
    let p = path();
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let new = replace_block(&text, name, body)
        .unwrap_or_else(|| panic!("README has no <!-- {name}:begin/end --> markers"));
    if std::env::var_os("INSCOAST_WRITE_README").is_some_and(|v| v == "1") {
        if new != text {
            std::fs::write(&p, &new).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            println!("README block {name} rewritten");
        }
        return;
    }
    assert!(
        new == text,
        "README block {name} differs from what the code produces; run `cargo xtask readme`.\nproduced:\n{body}"
    );
}
