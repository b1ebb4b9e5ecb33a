//! Hostile and careless input to `inscoast`: values that would overflow the statistics,
//! durations whose statistics would not fit in memory, coasts past the covariance
//! companion's horizon, campaigns whose errors outgrow f64, and run counts far beyond what
//! memory could index. Each is refused with one line on stderr naming the variable, the
//! value and the rule, and a non-zero exit code that is not a panic's, or (the run counts)
//! runs in flat memory.

mod common;

use common::{absent, assert_refused, run, run_line};

#[test]
fn overflowing_noise_and_bias_are_refused_before_any_run() {
    for (set, needles) in [
        (
            "gyro_white_dps=1e300",
            ["gyro_white_dps = 1e300", "must be <= 10"],
        ),
        (
            "gyro_bias_x_dps=1e300",
            ["gyro_bias_x_dps = 1e300", "must be <= 100"],
        ),
        (
            "init_pos_sigma_m=1e100",
            ["init_pos_sigma_m = 1e100", "must be <= 1000"],
        ),
        (
            "gyro_gm_tau_s=1e-300",
            ["gyro_gm_tau_s = 1e-300", "must be >= 0.001"],
        ),
        (
            "latitude_deg=89.9999",
            ["latitude_deg = 89.9999", "must be <= 89"],
        ),
    ] {
        let o = run(&["campaign", "--runs", "5", "--set", set]);
        assert_refused(&o, &needles);
    }
}

#[test]
fn a_campaign_that_fits_in_neither_layout_is_refused_with_the_memory_needed() {
    // 10⁷ runs over 10⁸ output times: neither the series nor every run's state fits.
    let o = run_line("campaign --runs 10000000 --duration-s 1e7", &[]);
    assert_refused(
        &o,
        &[
            "runs = 10000000",
            "100000001 output times",
            "GB holding the series",
            "GB holding every run's state",
            "--run-range",
        ],
    );
}

#[test]
fn a_campaign_whose_errors_outgrow_f64_is_refused_not_reported() {
    let dir = absent("outgrow");
    let o = run_line(
        "campaign --out {} --runs 4 --duration-s 1000000 --output-interval-s 1000 --set imu_rate_hz=1 --set gyro_bias_x_dps=100",
        &[&dir],
    );
    assert_refused(
        &o,
        &[
            "position error",
            "at t =",
            "must be finite",
            "likely parameter",
        ],
    );
    assert!(o.stdout.is_empty(), "a partial report was printed");
    // The streamed time series was being written: nothing of it is left behind.
    assert!(!dir.exists(), "{} was left behind", dir.display());
    let parent = std::fs::read_dir(std::env::temp_dir()).unwrap();
    let stem = dir.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        parent
            .filter_map(|e| e.ok())
            .all(|e| !e.file_name().to_string_lossy().contains(&stem)),
        "a staging directory was left behind"
    );
}

#[test]
fn a_covariance_table_beyond_the_horizon_or_too_long_is_refused() {
    let o = run_line("covariance --duration-s 1e7", &[]);
    assert_refused(&o, &["--duration-s 10000000", "86400", "horizon"]);
    let o = run_line("covariance --duration-s 1000 --interval-s 1e-6", &[]);
    assert_refused(&o, &["--interval-s 1e-6", "rows"]);
}

/// Peak resident memory (kB) of a running process, from /proc.
fn peak_rss_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmHWM:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn a_trillion_run_campaign_streams_in_flat_memory() {
    // Run-major holds one wave of chunks at a time: a slot for every chunk of 16 runs would
    // be 500 GB here. The campaign would run for weeks; two seconds show it running, small.
    for command in [
        "campaign --runs 1000000000000 --duration-s 1",
        "integrity --runs 1000000000000 --duration-s 1",
    ] {
        let mut child = common::command_line(command, &[])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_secs(2));
        let exited = child.try_wait().unwrap();
        let rss_kb = if exited.is_none() {
            peak_rss_kb(child.id())
        } else {
            0
        };
        let _ = child.kill();
        let out = child.wait_with_output().unwrap();
        assert!(
            exited.is_none(),
            "{command}: ended early ({exited:?}): {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(rss_kb < 200_000, "{command}: {rss_kb} kB resident");
    }
}

#[test]
fn a_campaign_partial_too_large_to_hold_is_refused_with_a_shorter_range_advised() {
    // A partial keeps every block's statistics at every output time: 10⁸ runs need 5.5 GB.
    let file = absent("huge-partial");
    let o = run_line(
        "campaign --runs 100000000 --run-range 0..100000000 --partial {}",
        &[&file],
    );
    assert_refused(
        &o,
        &["output_interval_s = 0.1", "GB", "a shorter run range"],
    );
    assert!(!file.exists());
}
