//! The shipped binaries cannot carry a seeded defect: the `mutations` feature of `inscoast`
//! is enabled only by this verification crate, and cargo resolves features per selected
//! package, so `cargo build --release -p inscoast-cli` and `cargo build --release -p
//! inscoast-fmu` (what `cargo xtask fmu` packages) build `inscoast` without it. A
//! workspace-wide build (`cargo test --workspace`) does unify the feature into every member,
//! which is why the FMU is packaged by its own `-p` build; the last check shows that this
//! unification is real, so the first two can fail.
//!
//! The same `cargo tree` also guards the test command's compile time: the FMU's own build
//! must resolve every third-party crate with the features the workspace build gives it (the
//! `workspace-hack` crate makes it so), or `cargo xtask test` compiles that crate and all above
//! it twice.
//!
//! No α: deterministic.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// What `cargo tree --offline ARGS` prints for this workspace.
fn cargo_tree(args: &[&str]) -> String {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["tree", "--offline"])
        .args(args)
        .output()
        .expect("cargo runs");
    assert!(
        o.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Every package of the `cargo tree` of `args`, with the feature sets it is built with
/// (a crate built for the host and for the target may have two).
fn features_by_package(args: &[&str]) -> BTreeMap<String, BTreeSet<String>> {
    let tree = cargo_tree(
        &[
            &["--prefix", "none", "--no-dedupe", "--format", "{p}|{f}"],
            args,
        ]
        .concat(),
    );
    let mut out = BTreeMap::<String, BTreeSet<String>>::new();
    for line in tree.lines() {
        if let Some((package, features)) = line.split_once('|') {
            out.entry(package.to_string())
                .or_default()
                .insert(features.to_string());
        }
    }
    out
}

/// The features of `inscoast` that cargo enables when building `selection`.
fn inscoast_features(selection: &[&str]) -> String {
    cargo_tree(&[&["-e", "normal,features", "-i", "inscoast"], selection].concat())
}

#[test]
fn release_builds_of_the_cli_and_the_fmu_have_no_seeded_defects() {
    for pkg in ["inscoast-fmu", "inscoast-cli"] {
        let tree = inscoast_features(&["-p", pkg]);
        assert!(
            tree.contains("inscoast v") && !tree.contains("feature \"mutations\""),
            "{pkg} enables inscoast's mutations feature:\n{tree}"
        );
    }
    let tree = inscoast_features(&["-p", "inscoast-verification"]);
    assert!(tree.contains("feature \"mutations\""), "{tree}");
    let tree = inscoast_features(&["--workspace"]);
    assert!(tree.contains("feature \"mutations\""), "{tree}");
}

#[test]
fn the_fmu_build_resolves_every_dependency_as_the_workspace_build_does() {
    let fmu = features_by_package(&["-p", "inscoast-fmu", "-e", "normal,build"]);
    let workspace = features_by_package(&["--workspace", "-e", "normal,build,dev"]);
    // Workspace members are compiled again anyway (another feature of inscoast, clippy's
    // driver); their path is in the package's name.
    let differ: Vec<String> = fmu
        .iter()
        .filter(|(p, f)| !p.contains('(') && workspace.get(*p) != Some(*f))
        .map(|(p, f)| format!("{p}: FMU {f:?}, workspace {:?}", workspace.get(p)))
        .collect();
    assert!(
        fmu.len() > 50 && differ.is_empty(),
        "{} packages resolved ({} differ: give each in workspace-hack/Cargo.toml the workspace build's features):\n{}",
        fmu.len(),
        differ.len(),
        differ.join("\n")
    );
}
