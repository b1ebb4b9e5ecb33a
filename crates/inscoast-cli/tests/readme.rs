//! The README's reproduced and calibration tables are what `inscoast reproduce` and
//! `inscoast calibrate` write now (run on a copy of the README, which must come back
//! unchanged; `cargo xtask readme` rewrites the real one), and the calibration agrees with
//! an independent computation: the τ at which PAPER.md's closed forms give the study's mean.
//!
//! The independent τ: each source pair alone, north and east errors zero-mean Gaussian with
//! equal variance σ² (gyros: Gauss–Markov q² ∫ G² with G(v) = g(τv²/2 − τ²v + τ³(1 − e^(−v/τ)))
//! plus white g² N² t⁵/20; accelerometers: q² ∫ (τv − τ²(1 − e^(−v/τ)))² plus N² t³/3; N =
//! σ per sample · √dt), so the horizontal error is Rayleigh with mean σ √(π/2). Solved here
//! by bisection, with none of the library's code. The Monte Carlo fit differs from it by its
//! sampling error: the assertion is |τ_fit − τ*| ≤ 4 SE_τ, with SE_τ the τ change of one
//! standard error of the mean (from the fit's own τ range, ±2√2 SE wide at 1000 runs):
//! α = 6.3e-5 per sensor (normal, two-sided 4σ). The closed forms leave out the Schuler and
//! Earth-rate terms and the sampling of the bias, together < 0.5 % of σ at 20 s, below
//! 0.1 SE.

mod common;

use common::{absent, bin, ok, run_line, scratch};
use inscoast::math;
use std::path::{Path, PathBuf};

fn readme() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md")
}

/// A copy of the README in a fresh scratch directory.
fn copy(name: &str) -> (String, PathBuf) {
    let d = scratch(name);
    let text = std::fs::read_to_string(readme()).unwrap();
    let f = d.join("README.md");
    std::fs::write(&f, &text).unwrap();
    (text, f)
}

fn assert_unchanged(before: &str, after: &Path, what: &str) {
    let after = std::fs::read_to_string(after).unwrap();
    assert!(
        before == after,
        "README's {what} differs from what the code produces; run `cargo xtask readme`.\n{}",
        first_difference(before, &after)
    );
}

fn first_difference(a: &str, b: &str) -> String {
    for (i, (x, y)) in a.lines().zip(b.lines()).enumerate() {
        if x != y {
            return format!("line {}:\n README: {x}\n code:   {y}", i + 1);
        }
    }
    "(length differs)".into()
}

#[test]
fn the_reproduced_table_is_what_reproduce_prints() {
    let (text, f) = copy("reproduce");
    let o = bin()
        .args(["reproduce", "--no-figures", "--readme"])
        .arg(&f)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_unchanged(&text, &f, "reproduced table");
}

const G_MPS2: f64 = 9.806; // local gravity at the study's site to 1e-4; σ scales with it
const DT_S: f64 = 0.01;
const T_S: f64 = 20.0;

/// Simpson's rule, 4000 intervals.
fn integral(f: impl Fn(f64) -> f64, t: f64) -> f64 {
    let n = 4000;
    let h = t / n as f64;
    let s: f64 = (0..=n)
        .map(|i| {
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            w * f(i as f64 * h)
        })
        .sum();
    s * h / 3.0
}

/// τ³(1 − e^(−x)) − τ² v + τ v²/2 (gyro) or τ v − τ²(1 − e^(−x)) (accelerometer), x = v/τ,
/// summed as a series where the closed form cancels.
fn kernel(gyro: bool, tau: f64, v: f64) -> f64 {
    let x = v / tau;
    if x < 0.5 {
        let (first, scale) = if gyro {
            (3, tau.powi(3))
        } else {
            (2, tau * tau)
        };
        // Σ_{k≥first} (−1)^(k−first) x^k / k!
        let mut term: f64 = (1..=first).map(|k| x / k as f64).product();
        let mut sum = 0.0;
        for k in first + 1..first + 30 {
            sum += term;
            term *= -x / k as f64;
        }
        return scale * sum;
    }
    let e = -math::expm1(-x);
    if gyro {
        tau.powi(3) * e - tau * tau * v + 0.5 * tau * v * v
    } else {
        tau * v - tau * tau * e
    }
}

/// Mean horizontal error at 20 s (m) of the gyro (or accelerometer) pair alone at τ.
fn closed_form_mean(gyro: bool, tau: f64) -> f64 {
    // The study's Table 2 values in SI units: 0.05 °/s (gyro), 0.001 g (accelerometer).
    let (q, white, gain) = if gyro {
        (0.05f64.to_radians(), 0.05f64.to_radians(), G_MPS2)
    } else {
        (0.001 * 9.806_65, 0.001 * 9.806_65, 1.0)
    };
    let n2 = white * white * DT_S;
    let white_var = if gyro {
        gain * gain * n2 * T_S.powi(5) / 20.0
    } else {
        n2 * T_S.powi(3) / 3.0
    };
    let var = (gain * q).powi(2) * integral(|v| kernel(gyro, tau, v).powi(2), T_S) + white_var;
    var.sqrt() * (std::f64::consts::PI / 2.0).sqrt()
}

/// The τ at which the closed form gives `target` (bisection in ln τ; the mean grows with τ).
fn closed_form_tau(gyro: bool, target: f64) -> f64 {
    let (mut lo, mut hi) = (math::log(0.01f64), math::log(1000f64));
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if closed_form_mean(gyro, math::exp(mid)) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    math::exp(0.5 * (lo + hi))
}

#[test]
fn the_calibration_table_is_current_and_agrees_with_the_closed_form() {
    let (text, f) = copy("calibrate");
    let json = f.with_file_name("fit.json");
    let o = bin()
        .args(["calibrate", "--readme"])
        .arg(&f)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_unchanged(&text, &f, "calibration table");
    let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    for (f, gyro, target) in [
        (&fit["fits"][0], true, 13.1),
        (&fit["fits"][1], false, 0.25),
    ] {
        let tau = f["tau_s"].as_f64().unwrap();
        let (lo, hi) = (
            f["tau_range_s"][0].as_f64().unwrap(),
            f["tau_range_s"][1].as_f64().unwrap(),
        );
        let se_tau = 0.5 * (hi - lo) / (2.0 * 2f64.sqrt());
        let theory = closed_form_tau(gyro, target);
        assert!(
            (tau - theory).abs() <= 4.0 * se_tau,
            "{}: Monte Carlo fit {tau:.4} s vs closed form {theory:.4} s (SE_τ {se_tau:.4} s)",
            f["parameter"]
        );
        println!(
            "{}: Monte Carlo fit {tau:.4} s, closed form {theory:.4} s, SE_τ {se_tau:.4} s",
            f["parameter"]
        );
    }
}

/// The rows of the first markdown table under the README heading `heading`: cells of each
/// row after the header and separator lines.
fn table_under(heading: &str) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(readme()).unwrap();
    let start = text
        .find(&format!("\n{heading}\n"))
        .unwrap_or_else(|| panic!("README has no {heading:?}"));
    let section = &text[start + heading.len() + 2..];
    let section = &section[..section.find("\n## ").unwrap_or(section.len())];
    let rows: Vec<Vec<String>> = section
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect();
    assert!(rows.len() > 2, "{heading}: no table");
    rows[2..].to_vec()
}

/// Whether `text` states a measured quantity with its unit: a number followed by one of the
/// units the measured tables use.
fn has_number_with_unit(text: &str) -> bool {
    const UNITS: [&str; 8] = ["ns", "µs", "ms", "s", "MB", "GB", "kB", "×"];
    let chars: Vec<char> = text.chars().collect();
    (0..chars.len()).any(|i| {
        chars[i].is_ascii_digit() && {
            let rest: String = chars[i + 1..]
                .iter()
                .skip_while(|c| c.is_ascii_digit() || **c == '.')
                .collect();
            let rest = rest.trim_start();
            UNITS.iter().any(|u| {
                rest.starts_with(u) && !rest[u.len()..].starts_with(|c: char| c.is_alphanumeric())
            })
        }
    })
}

/// Speed rows are measured, not generated, so they are checked for shape: every row names
/// the command that measures it and states its result with a unit (or, for instruction
/// counts, says what it counts).
#[test]
fn speed_table_rows_name_their_command_and_unit() {
    let rows = table_under("## Speed");
    for row in &rows {
        assert_eq!(row.len(), 4, "speed row must have 4 cells: {row:?}");
        let (what, command, result) = (&row[0], &row[1], &row[2]);
        assert!(
            command.contains('`'),
            "speed row without a command: {row:?}"
        );
        assert!(
            has_number_with_unit(result) || what.contains("instructions"),
            "speed row without a unit: {row:?}"
        );
    }
}

/// The test command's timing table: one row per step of `cargo xtask test`, each in seconds.
#[test]
fn test_command_timing_rows_state_seconds() {
    let rows = table_under("## Test command timing");
    assert!(rows.iter().any(|r| r[0].contains("total")), "{rows:?}");
    for row in &rows {
        assert!(
            row[1..]
                .iter()
                .all(|c| c.parse::<f64>().is_ok() || c.is_empty()),
            "timing cells must be seconds: {row:?}"
        );
    }
}

#[test]
fn unit_detection_needs_a_number_and_a_unit() {
    assert!(has_number_with_unit("328 ns per sample"));
    assert!(has_number_with_unit("1.64× faster"));
    assert!(has_number_with_unit("0.58 s CPU"));
    assert!(!has_number_with_unit("passes"));
    assert!(!has_number_with_unit("12 sources"));
    assert!(!has_number_with_unit("ns without a number"));
}

/// The README's summary.json table names exactly the keys `reproduce` writes: every
/// top-level key and every key of a scenario entry, no more, no fewer.
#[test]
fn the_summary_json_table_names_every_key_written() {
    let d = absent("summary");
    ok(run_line(
        "reproduce --runs 2 --duration-s 1 --no-figures --out {}",
        &[&d],
    ));
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("summary.json")).unwrap()).unwrap();
    let mut written: Vec<String> = doc.as_object().unwrap().keys().cloned().collect();
    for s in doc["scenarios"].as_array().unwrap() {
        for k in s.as_object().unwrap().keys() {
            let k = format!("scenarios[].{k}");
            if !written.contains(&k) {
                written.push(k);
            }
        }
    }
    written.sort();
    let mut documented: Vec<String> = table_under("### summary.json")
        .iter()
        .flat_map(|row| row[0].split(", ").map(|k| k.trim_matches('`').to_string()))
        .collect::<Vec<_>>();
    documented.sort();
    assert_eq!(
        documented, written,
        "README ### summary.json against the file"
    );
    let _ = std::fs::remove_dir_all(&d);
}
