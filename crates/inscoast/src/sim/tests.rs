//! The stepped simulation against its companion, its latches and its saved state.

use super::*;
use crate::integrity::{KOverride, protection_levels};

/// σ_h of the grid companion against a companion propagated every IMU sample along the
/// same truth (the midpoint rule per sample), at every grid point of 60 s.
fn grid_against_per_sample(p: &Parameters, inputs: &Inputs) -> f64 {
    let mut sim = Simulation::new(p).unwrap();
    sim.set_inputs(inputs);
    let mut reference = Companion::new(sim.config(), SourceSet::ALL);
    let dt = sim.config().dt_s;
    let k = sim.grid_samples();
    let mut worst: f64 = 0.0;
    for n in 1..=(60.0 / dt).round() as u64 {
        sim.advance_to(n as f64 * dt).unwrap();
        let here = sim.truth_point();
        reference.propagate(dt, &here.state, &here.f_n_mps2);
        if n.is_multiple_of(k) {
            let (a, b) = (
                sim.outputs().sigma_h_m,
                reference.nav_moments().horizontal_rms_m(),
            );
            worst = worst.max((a - b).abs() / b);
        }
    }
    worst
}

/// The latched flags against the exact rule on `run.errors()`, sample by sample.
fn latches_against_exact(p: &Parameters) -> (bool, bool) {
    let mut sim = Simulation::new(p).unwrap();
    let dt = sim.config().dt_s;
    let (mut hal, mut val) = (false, false);
    for n in 1..=2000u64 {
        sim.advance_to(n as f64 * dt).unwrap();
        let e = sim.run().errors();
        hal |= e.horizontal_m() > p.hal_m;
        val |= e.pos_ned_m.z.abs() > p.val_m;
        assert_eq!(
            (sim.hal_exceeded, sim.val_exceeded),
            (hal, val),
            "sample {n}"
        );
    }
    (hal, val)
}

#[test]
fn the_cheap_alert_checks_latch_exactly_as_the_exact_errors_do() {
    for traj in [0, 1] {
        let base = Parameters {
            truth_trajectory: traj,
            ..Default::default()
        };
        // A limit the error crosses, and one equal to the exact error at one sample
        // (the cheap check cannot decide there and falls back).
        let mut sim = Simulation::new(&base).unwrap();
        sim.advance_to(1000.0 * sim.config().dt_s).unwrap();
        let at = sim.run().errors();
        let half = latches_against_exact(&Parameters {
            hal_m: at.horizontal_m() * 0.5,
            val_m: at.pos_ned_m.z.abs() * 0.5,
            ..base.clone()
        });
        assert_eq!(half, (true, true), "the error crosses half its value");
        latches_against_exact(&Parameters {
            hal_m: at.horizontal_m(),
            val_m: at.pos_ned_m.z.abs(),
            ..base.clone()
        });
    }
}

#[test]
fn the_grid_companion_stays_within_1e_3_of_the_per_sample_one() {
    let d = Inputs::default();
    // Stationary: F constant, exact up to rounding.
    let still = grid_against_per_sample(&Parameters::default(), &d);
    assert!(still < 1e-9, "stationary: {still:e}");
    // The turn at the study's 3 °/s and at the table's 30 °/s limit (shorter interval).
    for rate in [3.0, 30.0] {
        let p = Parameters {
            truth_trajectory: 1,
            turn_rate_dps: rate,
            ..Default::default()
        };
        let turn = grid_against_per_sample(&p, &d);
        assert!(turn < 1e-3, "turn at {rate} °/s: {turn:e}");
    }
    // Truth from inputs, a body rolling steadily: the difference grows as the square of
    // the rotation per interval (measured 2.2e-3 at 10 °/s, 5.6e-4 at 5 °/s).
    let p = Parameters {
        truth_from_inputs: true,
        ..Default::default()
    };
    let rolling = |rate: f64| Inputs {
        truth_wx_dps: rate,
        ..Default::default()
    };
    let slow = grid_against_per_sample(&p, &rolling(5.0));
    let fast = grid_against_per_sample(&p, &rolling(10.0));
    assert!(slow < 1e-3, "truth from inputs at 5 °/s: {slow:e}");
    assert!(
        (fast / slow - 4.0).abs() < 0.5,
        "second order in the interval's rotation: {fast:e} at 10 °/s, {slow:e} at 5 °/s"
    );
}

#[test]
fn instances_of_one_configuration_share_the_grid_steps_bit_for_bit() {
    let p = Parameters {
        truth_trajectory: 1,
        turn_rate_dps: 7.0,
        ..Default::default()
    };
    let mut first = Simulation::new(&p).unwrap();
    first.advance_to(30.0).unwrap();
    let k = first.grid_samples();
    assert_eq!(k, 42, "3° at 7 °/s: 0.43 s, 42 samples");
    assert!(first.companion().steps_computed() <= 3000 / k);
    // Another run index: other INS errors, the same companion, taken from the memo.
    let mut second = Simulation::new(&Parameters { run_index: 5, ..p }).unwrap();
    second.advance_to(30.0).unwrap();
    assert_ne!(second.run().errors(), first.run().errors());
    assert_eq!(second.companion(), first.companion());
    assert_eq!(second.companion().steps_computed(), 0);
    // An instance that does not share computes the same bits itself.
    let mut alone = Simulation::new(&p).unwrap();
    alone.companion = Companion::new(alone.config(), SourceSet::ALL);
    alone.advance_to(30.0).unwrap();
    assert_eq!(alone.companion(), first.companion());
    assert_eq!(alone.companion().steps_computed(), 3000 / k);
    assert!(crate::covariance::shared_held_bytes() <= crate::covariance::SHARED_MAX_BYTES);
}

#[test]
fn protection_level_outputs_are_the_libraries_and_follow_the_tunable_risk() {
    let mut p = Parameters::default();
    let mut sim = Simulation::new(&p).unwrap();
    sim.advance_to(12.0).unwrap();
    let pl = protection_levels(sim.config(), &[12.0], 1e-7, KOverride::default()).unwrap()[0];
    let o = sim.outputs();
    assert!(
        (o.hpl_m - pl.hpl_m).abs() <= 1e-9 * pl.hpl_m,
        "{} {}",
        o.hpl_m,
        pl.hpl_m
    );
    assert!((o.vpl_m - pl.vpl_m).abs() <= 1e-9 * pl.vpl_m);
    // σ_D ≈ 0.55 m at 12 s: the 5.3 m limit is ≈ 10σ away.
    let (m, var) = sim.companion.nav_moments().vertical();
    let z = (p.val_m - m.abs()) / var.sqrt();
    assert!(o.p_val_exceeded > 0.0 && o.p_val_exceeded < 1e-15, "z {z}");
    p.integrity_risk = 1e-9;
    sim.set_tunable(&p);
    let o9 = sim.outputs();
    let ratio = protection::k_horizontal(1e-9) / protection::k_horizontal(1e-7);
    assert!((o9.hpl_m / o.hpl_m - ratio).abs() < 1e-12);
    assert!(o9.vpl_m > o.vpl_m);
    // The risk is part of the saved state.
    let saved = sim.save();
    let mut other = Simulation::new(&Parameters::default()).unwrap();
    other.restore(&saved).unwrap();
    assert_eq!(other.outputs().hpl_m.to_bits(), o9.hpl_m.to_bits());
}

#[test]
fn the_error_outputs_are_the_runs_errors_bit_for_bit() {
    for (traj, from_inputs) in [(0, false), (1, false), (0, true)] {
        let p = Parameters {
            truth_trajectory: traj,
            truth_from_inputs: from_inputs,
            ..Default::default()
        };
        let mut sim = Simulation::new(&p).unwrap();
        let dt = sim.config().dt_s;
        for n in [1u64, 7, 250, 2000] {
            sim.advance_to(n as f64 * dt).unwrap();
            let (o, e) = (sim.immediate_outputs(), sim.run().errors());
            let got = [
                o.pos_err_n_m,
                o.pos_err_e_m,
                o.pos_err_d_m,
                o.pos_err_h_m,
                o.vel_err_n_mps,
                o.vel_err_e_mps,
                o.vel_err_d_mps,
                o.att_err_roll_deg,
                o.att_err_pitch_deg,
                o.att_err_yaw_deg,
            ];
            let want = [
                e.pos_ned_m.x,
                e.pos_ned_m.y,
                e.pos_ned_m.z,
                e.horizontal_m(),
                e.vel_ned_mps.x,
                e.vel_ned_mps.y,
                e.vel_ned_mps.z,
                e.att_rpy_rad.x.to_degrees(),
                e.att_rpy_rad.y.to_degrees(),
                e.att_rpy_rad.z.to_degrees(),
            ];
            assert_eq!(
                got.map(f64::to_bits),
                want.map(f64::to_bits),
                "trajectory {traj}, from inputs {from_inputs}, sample {n}"
            );
        }
    }
}
