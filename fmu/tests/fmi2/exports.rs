//! The packaged binary exports exactly the FMI 2.0 Co-Simulation API: the 25 common and 9
//! co-simulation functions, nothing more, nothing less (read with `nm -D --defined-only`).

use std::collections::BTreeSet;
use std::process::Command;

use fmi::traits::FmiImport;

/// FMI 2.0 standard, sections 2.1 and 4.2 (the list is the standard's, not the FMU's).
const FMI2_CS_API: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// The unpacked FMU (kept alive: it owns the directory) and its binary's path.
fn packaged_binary() -> (fmi::fmi2::import::Fmi2Import, std::path::PathBuf) {
    let import = crate::common::import();
    let so = import
        .archive_path()
        .join("binaries")
        .join("linux64")
        .join("InsCoast.so");
    assert!(so.exists(), "{} missing from the FMU", so.display());
    (import, so)
}

#[test]
fn exported_symbols_are_exactly_the_fmi2_api() {
    let (_import, so) = packaged_binary();
    let out = Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(&so)
        .output()
        .expect("nm (binutils) must be installed to check the exports");
    assert!(
        out.status.success(),
        "nm failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut exported = BTreeSet::new();
    for line in text.lines() {
        // "<address> <type> <name>"; every defined dynamic symbol counts, code or data.
        let fields: Vec<&str> = line.split_whitespace().collect();
        if let [_, kind, name] = fields[..] {
            assert_eq!(kind, "T", "{name} is exported as {kind}, not as a function");
            exported.insert(name.to_string());
        } else {
            panic!("unexpected nm line: {line:?}");
        }
    }
    let wanted: BTreeSet<String> = FMI2_CS_API.iter().map(|s| s.to_string()).collect();
    let extra: Vec<_> = exported.difference(&wanted).collect();
    let missing: Vec<_> = wanted.difference(&exported).collect();
    assert!(
        extra.is_empty() && missing.is_empty(),
        "exports differ from the FMI 2.0 CS API: extra {extra:?}, missing {missing:?}"
    );
    assert_eq!(exported.len(), 34);
}

/// No general dynamic matrix product is linked into the FMU: nalgebra routes those to the
/// `matrixmultiply` crate, which picks its kernel (FMA or not) on the CPU it runs on, so
/// σ, p_hal and the protection levels would differ in their last bits between machines.
/// Every function of that crate carries its name (symbols, panic locations), and the
/// linker drops what nothing calls: one reachable product puts the name into the binary.
#[test]
fn the_binary_links_no_run_time_dispatched_matrix_kernel() {
    let (_import, so) = packaged_binary();
    let bytes = std::fs::read(&so).unwrap_or_else(|e| panic!("{}: {e}", so.display()));
    let name = b"matrixmultiply";
    let hits = bytes.windows(name.len()).filter(|w| w == name).count();
    assert_eq!(
        hits,
        0,
        "{} links the matrixmultiply crate ({hits} mentions)",
        so.display()
    );
}
