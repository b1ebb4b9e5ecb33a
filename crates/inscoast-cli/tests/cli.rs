//! The `inscoast` binary end to end: bad input is answered with one line naming the problem,
//! a non-zero exit code and no files; good input writes complete outputs with no staging
//! leftovers; the numbers do not depend on `--threads`; run i of the CLI is the library's
//! run i (which is the FMU's `run_index = i`). String checks are for formatting only; the
//! numbers are checked against theory in `readme.rs` and the verification suite.

mod common;

use common::{
    assert_one_line_error, bin, command_line, entries, ok, run, run_line, scratch, summary_without,
};
use inscoast::{ModelConfig, Parameters, Run};
use std::sync::Arc;

#[test]
fn unknown_parameter_is_named_and_nothing_is_written() {
    let d = scratch("unknown");
    let out_dir = d.join("out");
    let dump = d.join("final.json");
    let o = run_line(
        "campaign --runs 2 --duration-s 0.1 --set gyro_tau=3 --out {} --dump-final {}",
        &[&out_dir, &dump],
    );
    assert_one_line_error(&o, &["gyro_tau", "no parameter"]);
    assert!(entries(&d).is_empty(), "left behind: {:?}", entries(&d));
}

#[test]
fn negative_sigma_is_named_with_its_rule() {
    let d = scratch("negative");
    let out_dir = d.join("out");
    for cmd in ["campaign", "reproduce"] {
        let o = run_line(
            &format!("{cmd} --runs 2 --set gyro_white_dps=-0.05 --out {{}}"),
            &[&out_dir],
        );
        assert_one_line_error(&o, &["gyro_white_dps", "-0.05", ">= 0"]);
    }
    let o = run_line("campaign --runs 2 --set init_pos_sigma_m=abc", &[]);
    assert_one_line_error(&o, &["init_pos_sigma_m", "real number"]);
    assert!(entries(&d).is_empty(), "left behind: {:?}", entries(&d));
}

#[test]
fn zero_runs_and_other_bad_numbers_are_refused() {
    let d = scratch("zero");
    let out_dir = d.join("out");
    let o = run_line("reproduce --runs 0 --out {}", &[&out_dir]);
    assert_one_line_error(&o, &["--runs", "at least 1"]);
    let o = run_line("campaign --runs 0", &[]);
    assert_one_line_error(&o, &["--runs"]);
    let o = run_line("campaign --runs 3 --duration-s -1", &[]);
    assert_one_line_error(&o, &["--duration-s", "> 0"]);
    let o = run_line("campaign --runs 3 --threads 0", &[]);
    assert_one_line_error(&o, &["--threads"]);
    // A hundred thousand OS threads would take minutes and gigabytes to start.
    let o = run_line("campaign --runs 3 --threads 100000", &[]);
    assert_one_line_error(&o, &["--threads", "'100000'", "from 1 to 1024"]);
    // A real far out of range is written as one word, and the sample count it gives is
    // the real one, not a saturated integer.
    let o = run_line("campaign --runs 3 --duration-s 1e300", &[]);
    assert_one_line_error(&o, &["duration_s = 1e300", "1e302 IMU samples", "2^53"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.len() < 160, "{err:?}");
    let o = run_line("campaign --runs 3 --duration-s 0.001", &[]);
    assert_one_line_error(&o, &["duration_s", "shorter than one IMU sample"]);
    // Outputs fall on IMU samples (100 Hz): a nanosecond interval is refused, not rounded up.
    let o = run_line("campaign --runs 3 --output-interval-s 1e-9", &[]);
    assert_one_line_error(&o, &["output_interval_s = 1e-9", "half an IMU sample"]);
    // One run has no standard deviation, so the fit's τ range would be NaN.
    let o = run_line("calibrate --runs 1", &[]);
    assert_one_line_error(&o, &["--runs", ">= 2"]);
    // A negative seed is a value to refuse, not an unknown flag.
    let o = run_line("campaign --runs 3 --seed -5", &[]);
    assert_one_line_error(&o, &["'-5' for '--seed", "from 0 to 2147483647"]);
    let o = run_line("campaign --runs 3 --set run_index=4", &[]);
    assert_one_line_error(&o, &["run_index"]);
    let o = run(&["campaign", "--runs", "3", "--only", "gyros,wheels"]);
    assert_one_line_error(&o, &["--only", "wheels"]);
    let o = run_line("campaign --bogus", &[]);
    assert_one_line_error(&o, &["--bogus"]);
    assert!(entries(&d).is_empty(), "left behind: {:?}", entries(&d));
}

#[test]
fn unwritable_destinations_fail_before_any_work() {
    let d = scratch("unwritable");
    // A regular file where a directory is needed: no user, not even root, can write below it.
    let file = d.join("plain-file");
    std::fs::write(&file, b"x").unwrap();
    let below = file.join("out");
    let o = run_line("reproduce --runs 2 --duration-s 0.1 --out {}", &[&below]);
    assert_one_line_error(&o, &["--out", "cannot write"]);
    let o = run_line(
        "campaign --runs 2 --duration-s 0.1 --dump-final {}",
        &[&below],
    );
    assert_one_line_error(&o, &["--dump-final", "cannot write"]);
    let o = run_line("reproduce --runs 2 --duration-s 0.1 --out {}", &[&file]);
    assert_one_line_error(&o, &["--out", "not a directory"]);
    let missing_parent = d.join("no").join("such").join("dir");
    let o = run_line(
        "campaign --runs 2 --duration-s 0.1 --out {}",
        &[&missing_parent],
    );
    assert_one_line_error(&o, &["--out"]);
    assert_eq!(entries(&d), vec!["plain-file".to_string()]);
}

#[test]
fn campaign_writes_complete_outputs_and_matches_the_library_run_by_run() {
    let d = scratch("good");
    let out_dir = d.join("out");
    let dump = d.join("final.json");
    ok(run_line(
        "campaign --runs 20 --duration-s 1 --seed 7 --out {} --dump-final {}",
        &[&out_dir, &dump],
    ));
    assert_eq!(
        entries(&d),
        vec!["final.json".to_string(), "out".to_string()]
    );
    assert_eq!(
        entries(&out_dir),
        vec!["summary.json".to_string(), "timeseries.csv".to_string()]
    );
    let csv = std::fs::read_to_string(out_dir.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 11, "header + t = 0, 0.1, …, 1 s");
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&dump).unwrap()).unwrap();
    let runs = doc["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 20);
    let p = Parameters {
        seed: 7,
        ..Default::default()
    };
    let cfg = Arc::new(ModelConfig::new(&p).unwrap());
    for (i, r) in runs.iter().enumerate() {
        let mut run = Run::new(cfg.clone(), i as u64);
        run.step_n(100);
        let e = run.errors().pos_ned_m;
        assert_eq!(r["run_index"].as_u64(), Some(i as u64));
        assert_eq!(r["pos_err_n_m"].as_f64(), Some(e.x), "run {i}");
        assert_eq!(r["pos_err_e_m"].as_f64(), Some(e.y), "run {i}");
        assert_eq!(r["pos_err_d_m"].as_f64(), Some(e.z), "run {i}");
    }
    // Writing into an existing directory replaces the files and leaves no staging directory.
    ok(run_line(
        "campaign --runs 5 --duration-s 0.5 --out {}",
        &[&out_dir],
    ));
    assert_eq!(
        entries(&out_dir),
        vec!["summary.json".to_string(), "timeseries.csv".to_string()]
    );
    assert_eq!(
        std::fs::read_to_string(out_dir.join("timeseries.csv"))
            .unwrap()
            .lines()
            .count(),
        1 + 6
    );
}

#[test]
fn thread_count_does_not_change_the_summary() {
    let d = scratch("threads");
    let summary = |threads: &str| -> serde_json::Value {
        let dir = d.join(format!("t{threads}"));
        ok(run_line(
            &format!("campaign --runs 40 --duration-s 2 --threads {threads} --out {{}}"),
            &[&dir],
        ));
        // What legitimately differs between the two invocations.
        summary_without(&dir, &["threads", "compute_time_s", "command"])
    };
    let one = summary("1");
    assert_eq!(one, summary("2"));
    assert_eq!(one, summary("4"));
}

/// `INSCOAST_SIMD` forces a path, `summary.json` names it, and every path this CPU has
/// writes the same summary; a bad value is one line naming the variable.
#[test]
fn every_simd_path_writes_the_same_summary_and_names_itself() {
    use inscoast::simd::SimdPath;
    let d = scratch("simd");
    let summary = |path: SimdPath| -> serde_json::Value {
        let dir = d.join(path.name());
        let o = ok(bin()
            .env("INSCOAST_SIMD", path.name())
            .args(["campaign", "--runs", "21", "--duration-s", "2", "--out"])
            .arg(&dir)
            .output()
            .unwrap());
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            stdout.contains(&format!("{} SIMD path", path.name())),
            "{stdout}"
        );
        let mut v = summary_without(&dir, &["compute_time_s", "command"]);
        assert_eq!(v["simd_path"], path.name());
        assert_eq!(v["simd_lanes"], path.lanes());
        let m = v.as_object_mut().unwrap();
        m.remove("simd_path");
        m.remove("simd_lanes");
        v
    };
    let base = summary(SimdPath::Sse2);
    for path in SimdPath::ALL.into_iter().filter(|p| p.is_available()) {
        assert_eq!(base, summary(path), "{path}");
    }
    let o = bin()
        .env("INSCOAST_SIMD", "neon")
        .args(["campaign", "--runs", "3", "--duration-s", "1"])
        .output()
        .unwrap();
    assert_one_line_error(&o, &["INSCOAST_SIMD", "neon", "sse2, avx2, avx512"]);
}

/// glibc's libm picks an FMA or a plain variant of sin, exp, atan … by the CPU it runs on,
/// and the two differ in the last bit for about 5 in 10 000 arguments on this machine.
/// `GLIBC_TUNABLES` hides FMA and AVX2 from glibc as an older x86-64 would, and the SSE2
/// path is forced beside it: every number the CLI writes must stay the same bits. The 60 s
/// coordinated turn evaluates its heading's sine and cosine at 6000 distinct angles, so a
/// model function left on the system's libm shows (it did, before the model's functions
/// came from the pure-Rust libm); the companion and the importance sampler add the
/// quadratures, the normal tails and the quantiles.
#[test]
fn glibcs_cpu_specific_variants_change_no_number() {
    let d = scratch("libm");
    let outputs = |older_cpu: bool| -> Vec<(&'static str, String)> {
        let dir = d.join(if older_cpu { "older" } else { "this" });
        let (campaign, finals, integrity) = (
            dir.join("campaign"),
            dir.join("finals.json"),
            dir.join("integrity"),
        );
        std::fs::create_dir_all(&dir).unwrap();
        let run = |line: &str, paths: &[&std::path::Path]| {
            let mut cmd = command_line(line, paths);
            if older_cpu {
                cmd.env("GLIBC_TUNABLES", "glibc.cpu.hwcaps=-AVX2,-FMA")
                    .env("INSCOAST_SIMD", "sse2");
            }
            ok(cmd.output().unwrap())
        };
        let turn = "--set truth_trajectory=1";
        run(
            &format!("campaign --runs 16 --duration-s 60 {turn} --out {{}} --dump-final {{}}"),
            &[&campaign, &finals],
        );
        let cov = run(
            &format!("covariance --duration-s 60 --interval-s 0.5 {turn}"),
            &[],
        );
        // integrity.json holds no field of the invocation (those are in integrity_run.json).
        run(
            "integrity --runs 64 --duration-s 10 --no-figures --out {}",
            &[&integrity],
        );
        let read = |p: std::path::PathBuf| std::fs::read_to_string(p).unwrap();
        let summary = summary_without(
            &campaign,
            &["compute_time_s", "command", "simd_path", "simd_lanes"],
        );
        vec![
            ("finals.json", read(finals)),
            (
                "campaign/timeseries.csv",
                read(campaign.join("timeseries.csv")),
            ),
            ("campaign/summary.json", summary.to_string()),
            ("covariance's table", String::from_utf8(cov.stdout).unwrap()),
            (
                "integrity/integrity.json",
                read(integrity.join("integrity.json")),
            ),
        ]
    };
    for ((name, this), (_, older)) in outputs(false).into_iter().zip(outputs(true)) {
        let first = this.lines().zip(older.lines()).position(|(a, b)| a != b);
        assert!(
            this == older,
            "{name} differs on an older CPU's libm, first at line {first:?}"
        );
    }
}

#[test]
fn reproduce_writes_summary_csv_and_figures() {
    let d = scratch("reproduce");
    let out_dir = d.join("out");
    let o = ok(run_line(
        "reproduce --runs 24 --duration-s 2 --out {}",
        &[&out_dir],
    ));
    let stdout = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "initial velocity",
        "gyros",
        "Jarque–Bera",
        "first h > 15.3 m",
        "study mean",
    ] {
        assert!(stdout.contains(needle), "table lacks {needle:?}:\n{stdout}");
    }
    let files = entries(&out_dir);
    for f in [
        "summary.json",
        "timeseries_all.csv",
        "timeseries_gyros.csv",
        "runs_all.png",
        "hist_ned_gyros.png",
        "hist_ned_gyros.svg",
        "attitude_vs_gyro.png",
        "horizontal_by_source.png",
    ] {
        assert!(files.contains(&f.to_string()), "{f} missing from {files:?}");
    }
    assert!(
        !files.iter().any(|f| f.starts_with('.')),
        "staging left: {files:?}"
    );
    let png = std::fs::read(out_dir.join("runs_all.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("summary.json")).unwrap()).unwrap();
    let sc = s["scenarios"].as_array().unwrap();
    assert_eq!(sc.len(), 6);
    assert_eq!(sc[4]["name"], "gyros");
    assert_eq!(sc[4]["study"]["mean_h_m"], 13.1);
    assert_eq!(sc[0]["runs"], 24);
}

#[test]
fn help_explains_units() {
    let o = run_line("campaign --help", &[]);
    assert!(o.status.success());
    let h = String::from_utf8_lossy(&o.stdout);
    for needle in ["(s)", "--set", "NAME=VALUE", "--only", "--dump-final"] {
        assert!(h.contains(needle), "help lacks {needle:?}");
    }
    let o = run_line("params", &[]);
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(t.contains("gyro_gm_tau_s") && t.contains("deg/s"), "{t}");
}

#[test]
fn calibration_says_when_the_target_cannot_be_reached() {
    // With a hundredfold weaker gyro drive no τ gives the study's 13.1 m.
    let o = run_line("calibrate --runs 8 --set gyro_gm_drive_dps=0.0005", &[]);
    assert_one_line_error(&o, &["gyro_gm_tau_s", "13.1", "outside"]);
}

#[test]
fn covariance_prints_the_closed_form_for_initial_velocity() {
    // Initial velocity alone: σ_r = σ_v·t well inside the Schuler period — 0.004 m/s × 20 s
    // horizontally, 0.01 m/s × 20 s vertically.
    let o = ok(run_line(
        "covariance --only init_velocity --interval-s 10",
        &[],
    ));
    let text = String::from_utf8_lossy(&o.stdout);
    let last = text
        .lines()
        .find(|l| l.trim_start().starts_with("20.00"))
        .unwrap_or_else(|| panic!("no 20 s row:\n{text}"));
    let cells: Vec<f64> = last
        .split_whitespace()
        .take(4)
        .map(|c| c.parse().unwrap())
        .collect();
    assert!(
        (cells[1] - 0.08).abs() < 1e-4 && (cells[2] - 0.08).abs() < 1e-4,
        "{last}"
    );
    assert!((cells[3] - 0.2).abs() < 1e-4, "{last}");
    let o = run_line("covariance --set gyro_gm_tau_s=0", &[]);
    assert_one_line_error(&o, &["gyro_gm_tau_s", ">= 0.001"]);
}
