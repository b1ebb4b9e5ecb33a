//! The campaign at any scale: partials of run ranges merged by `inscoast campaign --merge`
//! give the files one machine writes, and a coast of any length streams its time series.

mod common;

use common::{assert_refused, ok, run, run_line, summary_without};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("inscoast-scale-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_file(&d);
    d
}

/// summary.json without the three fields that describe the invocation (its command line,
/// its compute time, its thread count), parsed.
fn summary(dir: &Path) -> serde_json::Value {
    summary_without(dir, &["command", "compute_time_s", "threads"])
}

/// Three partials (one of them ending off a block edge), merged in a shuffled order, give
/// the one-machine timeseries.csv byte for byte and its summary.json field for field; a
/// gap, an overlap and a partial of another seed are refused in one line.
#[test]
fn partials_merge_into_the_files_one_machine_writes() {
    let config = "--duration-s 3 --seed 11 --off gyro_white";
    let one = tmp("one");
    ok(run_line(
        &format!("campaign --runs 2100 --out {{}} {config}"),
        &[&one],
    ));
    let parts: Vec<PathBuf> = (0..3).map(|i| tmp(&format!("p{i}.bin"))).collect();
    for (range, file, threads) in [
        ("0..1024", &parts[0], "1"),
        ("1024..2048", &parts[1], "2"),
        ("2048..2100", &parts[2], "1"),
    ] {
        ok(run_line(
            &format!("campaign --run-range {range} --partial {{}} --threads {threads} {config}"),
            &[file],
        ));
    }
    let merged = tmp("merged");
    let p = |i: usize| parts[i].to_str().unwrap();
    ok(run(&[
        "campaign",
        "--merge",
        p(2),
        p(0),
        p(1),
        "--out",
        merged.to_str().unwrap(),
    ]));
    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).unwrap();
    assert_eq!(csv(&one), csv(&merged), "timeseries.csv differs");
    assert_eq!(csv(&one).iter().filter(|&&b| b == b'\n').count(), 32);
    assert_eq!(summary(&one), summary(&merged));
    for (files, needle) in [
        (vec![p(0), p(2)], "gap"),
        (vec![p(0), p(1), p(1), p(2)], "overlap"),
        (vec![p(1), p(2)], "start at run 0"),
    ] {
        let o = run(&[&["campaign", "--merge"][..], &files[..]].concat());
        assert_refused(&o, &[needle]);
    }
    let other = tmp("other.bin");
    ok(run_line(
        "campaign --run-range 0..1024 --partial {} --duration-s 3 --seed 12 --off gyro_white",
        &[&other],
    ));
    let o = run(&["campaign", "--merge", other.to_str().unwrap(), p(1), p(2)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("parameters differ"), "{err}");
    for f in parts.iter().chain([&other]) {
        let _ = std::fs::remove_file(f);
    }
    let _ = std::fs::remove_dir_all(&one);
    let _ = std::fs::remove_dir_all(&merged);
}

/// With every source off the errors stay exactly zero, so a long coast stays finite: its
/// time series streams (time-major, far more output times than the series layout takes)
/// with one CSV row per output time.
#[test]
fn a_long_perfect_sensor_coast_streams_its_time_series() {
    let off = "init_position,init_velocity,init_attitude,gyro_gauss_markov,gyro_white,\
               accel_gauss_markov,accel_white,gyro_const_bias,accel_const_bias,gyro_turn_on,\
               accel_turn_on,gyro_scale_factor,accel_scale_factor,gyro_misalignment,\
               accel_misalignment,gyro_rate_random_walk,accel_rate_random_walk";
    let dir = tmp("long");
    ok(run_line(
        &format!("campaign --runs 1 --duration-s 20000 --off {off} --out {{}}"),
        &[&dir],
    ));
    let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert_eq!(text.lines().count(), 1 + 200_001);
    let last = text.lines().last().unwrap();
    assert!(last.starts_with("20000,0,0,"), "{last}");
    let _ = std::fs::remove_dir_all(&dir);
}
