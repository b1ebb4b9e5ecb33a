//! The FMU's outputs do not depend on which of glibc's CPU-specific libm variants the host
//! gets. glibc picks an FMA or a plain variant of sin, exp, atan … by the CPU it runs on,
//! and they differ in the last bit for about 5 in 10 000 arguments here; the model's
//! functions come from the pure-Rust libm instead. The test runs the coordinated turn
//! through the packaged FMU in two child processes of this test binary, one with FMA and
//! AVX2 hidden from glibc as an older x86-64 would, and compares every output after every
//! step bit for bit. (Before the model left the system's libm, 3262 of the turn's 13 222
//! outputs read once a second differed this way.)

use crate::common::*;
use fmi::fmi2::instance::{CoSimulation, Common};
use std::process::Command;

/// Set in a child: the file its outputs go to.
const CHILD_OUT: &str = "INSCOAST_TEST_CPU_VARIANT_OUT";
const NAME: &str = "cpu_variants::outputs_do_not_depend_on_glibcs_cpu_variants";
/// 0.01 s steps of the run: 60 s.
const STEPS: usize = 6000;

/// 60 s of the built-in turn with GNSS for the first 5 s, 0.01 s steps: every output after
/// every step, as bit patterns.
fn turn_outputs() -> Vec<u64> {
    let import = import();
    let mut inst = import.instantiate_cs("cpu-variants", false, false).unwrap();
    Common::setup_experiment(&mut inst, None, 0.0, Some(60.0)).unwrap();
    Common::set_integer(&mut inst, &[vr("seed"), vr("truth_trajectory")], &[11, 1]).unwrap();
    Common::enter_initialization_mode(&mut inst).unwrap();
    Common::exit_initialization_mode(&mut inst).unwrap();
    let mut all = Vec::new();
    for k in 0..STEPS {
        let gnss = k < 500;
        Common::set_boolean(&mut inst, &[vr("gnss_available")], &[gnss as i32]).unwrap();
        inst.do_step(k as f64 * 0.01, 0.01, true)
            .unwrap_or_else(|e| panic!("fmi2DoStep at step {k}: {e}"));
        all.extend(fmu_outputs(&mut inst));
    }
    all
}

#[test]
fn outputs_do_not_depend_on_glibcs_cpu_variants() {
    if let Some(out) = std::env::var_os(CHILD_OUT) {
        let bytes: Vec<u8> = turn_outputs()
            .iter()
            .flat_map(|b| b.to_le_bytes())
            .collect();
        std::fs::write(out, bytes).unwrap();
        return;
    }
    let dir = std::env::temp_dir().join(format!("inscoast-fmu-cpu-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let child = |older_cpu: bool| -> Vec<u64> {
        let out = dir.join(if older_cpu { "older" } else { "this" });
        let mut cmd = Command::new(std::env::current_exe().unwrap());
        cmd.args(["--exact", NAME, "--test-threads", "1"])
            .env(CHILD_OUT, &out);
        if older_cpu {
            cmd.env("GLIBC_TUNABLES", "glibc.cpu.hwcaps=-AVX2,-FMA");
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
        let bytes = std::fs::read(&out).unwrap();
        bytes
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let (this, older) = (child(false), child(true));
    let _ = std::fs::remove_dir_all(&dir);
    let per_step = this.len() / STEPS;
    assert!(per_step > 10 && this.len() == older.len());
    if let Some(i) = (0..this.len()).find(|&i| this[i] != older[i]) {
        let (step, row) = (i / per_step, i % per_step);
        let names = differing(
            &this[step * per_step..][..per_step],
            &older[step * per_step..][..per_step],
        );
        panic!("after step {step} (output {row}) an older CPU's libm gives other bits: {names:?}");
    }
}
