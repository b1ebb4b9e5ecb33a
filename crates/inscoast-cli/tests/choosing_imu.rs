//! The README's "Choosing an IMU" section: every table row and every line of the worked
//! examples is what the commands print now (a stale number fails here), and bad IMU input is
//! one line naming the problem.

mod common;

fn inscoast(args: &[&str]) -> String {
    let o = common::run(args);
    assert!(
        o.status.success(),
        "inscoast {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).expect("utf-8")
}

fn section() -> String {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md"))
        .expect("README.md");
    let a = readme
        .find("<!-- choosing-imu:begin -->")
        .expect("begin marker");
    let b = readme
        .find("<!-- choosing-imu:end -->")
        .expect("end marker");
    readme[a..b].to_string()
}

/// Every markdown table row of `out` (and, for an inverse answer, every result line) is in
/// the section.
fn assert_shown(out: &str, what: &str, answer: bool) {
    let sec = section();
    let lines: Vec<&str> = out
        .lines()
        .filter(|l| {
            l.starts_with("| `")
                || (answer && (l.starts_with("  ") || l.starts_with("This configuration")))
        })
        .collect();
    assert!(!lines.is_empty(), "{what}: nothing to compare");
    for l in lines {
        assert!(
            sec.contains(l.trim_end()),
            "README \"Choosing an IMU\" is stale for {what}: missing\n{l}"
        );
    }
}

#[test]
fn the_readme_preset_and_coast_time_tables_are_what_the_commands_print() {
    assert_shown(&inscoast(&["imu", "list"]), "imu list", false);
    assert_shown(&inscoast(&["design"]), "design", false);
    assert_shown(
        &inscoast(&[
            "design",
            "--set",
            "init_roll_sigma_deg=0",
            "--set",
            "init_pitch_sigma_deg=0",
            "--set",
            "init_yaw_sigma_deg=0",
        ]),
        "design without initial attitude error",
        false,
    );
}

#[test]
fn the_readme_worked_inverse_examples_are_what_the_command_prints() {
    for args in [
        [
            "design",
            "--imu",
            "study",
            "--limit-m",
            "15.3",
            "--coast-s",
            "16",
            "--group",
            "gyros",
        ],
        [
            "design",
            "--imu",
            "adis16470",
            "--limit-m",
            "15.3",
            "--coast-s",
            "30",
            "--group",
            "init_attitude",
        ],
    ] {
        let out = inscoast(&args);
        // The preset table is checked above; here the inverse answer.
        let answer: String = out
            .lines()
            .skip_while(|l| !l.starts_with("This configuration"))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_shown(&answer, &args.join(" "), true);
    }
}

#[test]
fn bad_imu_input_is_one_line_naming_it() {
    for (args, needle) in [
        (vec!["design", "--imu", "nosuch"], "--imu nosuch"),
        (
            vec!["campaign", "--runs", "2", "--imu", "nosuch"],
            "--imu nosuch",
        ),
        (vec!["design", "--group", "gyros"], "--coast-s"),
        (vec!["design", "--risk", "0"], "--risk"),
        // Beyond the companion's horizon: named by the flag, not by an internal time grid.
        (
            vec!["design", "--max-coast-s", "1e300"],
            "'1e300' for '--max-coast-s",
        ),
        (
            vec!["design", "--coast-s", "1e5", "--group", "gyros"],
            "at most 86400",
        ),
        (
            vec!["design", "--coast-s", "1e-9", "--group", "gyros"],
            "--coast-s 1e-9: is shorter than one IMU sample (0.01 s)",
        ),
        // A real written as one word, not 300 digits.
        (
            vec!["covariance", "--duration-s", "1e300"],
            "--duration-s 1e300: must be at most 86400 s",
        ),
        (
            vec![
                "design",
                "--imu",
                "adis16470",
                "--set",
                "gyro_bias_corr_time_s=0.01",
            ],
            "gyro_bias_instability_dph",
        ),
        (
            vec!["covariance", "--set", "gyro_arw_deg_rth=100"],
            "gyro_arw_deg_rth",
        ),
    ] {
        common::assert_one_line_error(&common::run(&args), &[needle]);
    }
}
