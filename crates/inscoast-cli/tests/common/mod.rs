//! What the CLI's end-to-end tests share: running the `inscoast` binary (from an argument
//! list or a command line), scratch directories, directory listings, `summary.json` without
//! the fields of the invocation, and the one-line error checks.

// Each test file uses a part of these.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_inscoast"))
}

/// Runs `inscoast args…`.
pub fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("binary runs")
}

/// `inscoast` with the whitespace-separated words of `line`, each word `{}` replaced by the
/// next of `paths` (paths in the scratch directories have no spaces; they are passed as
/// single arguments anyway), not yet run.
pub fn command_line(line: &str, paths: &[&Path]) -> Command {
    let mut paths = paths.iter();
    let mut cmd = bin();
    for word in line.split_whitespace() {
        if word == "{}" {
            cmd.arg(paths.next().expect("a path for every {}"));
        } else {
            cmd.arg(word);
        }
    }
    assert!(paths.next().is_none(), "more paths than {{}} in {line:?}");
    cmd
}

/// Runs [`command_line`].
pub fn run_line(line: &str, paths: &[&Path]) -> Output {
    command_line(line, paths).output().expect("binary runs")
}

/// `o`, after checking that it succeeded (stderr shown otherwise).
pub fn ok(o: Output) -> Output {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// A scratch path for one test, named after the test file and `name`, that does not exist
/// yet (for a command that must create it).
pub fn absent(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "inscoast-{}-{name}-{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A fresh, empty scratch directory for one test, named after the test file and `name`.
pub fn scratch(name: &str) -> PathBuf {
    let d = absent(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The names in `dir`, sorted.
pub fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `dir/summary.json` parsed, with `keys` (which describe the invocation, not the results)
/// removed; each of them must be there.
pub fn summary_without(dir: &Path, keys: &[&str]) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    let m = v.as_object_mut().unwrap();
    for k in keys {
        assert!(m.remove(*k).is_some(), "summary.json has no {k}");
    }
    v
}

/// Asserts a failure with exactly one line on stderr that contains every `needles`, and no
/// panic.
pub fn assert_one_line_error(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "expected failure, got success; stderr: {err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err:?}");
    for n in needles {
        assert!(err.contains(n), "{err:?} does not name {n:?}");
    }
    assert!(
        !err.contains("panicked") && !err.contains("internal error"),
        "{err}"
    );
}

/// [`assert_one_line_error`] with exit code 1: the input was parsed, and the model or the
/// command refused it.
pub fn assert_refused(out: &Output, needles: &[&str]) {
    assert_eq!(
        out.status.code(),
        Some(1),
        "exit status {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    assert_one_line_error(out, needles);
}
