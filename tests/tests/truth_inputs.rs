//! The `truth_*` inputs are used: with `truth_from_inputs` the built-in turn's own samples,
//! fed through the inputs, give the built-in turn's outputs, and a true yaw rate changes the
//! attitude error by what the gyro's drawn scale factor predicts. (The FMU's equivalence
//! test shows the FMU passes the same inputs to this library code unchanged, so together
//! they show the FMU's truth inputs reach the model.)
//!
//! No α: deterministic.

use inscoast::CoordinatedTurn;
use inscoast::sim::Simulation;
use inscoast::{ModelConfig, Parameters};
use model_description::{Inputs, Outputs};

fn errors(o: &Outputs) -> [f64; 9] {
    [
        o.pos_err_n_m,
        o.pos_err_e_m,
        o.pos_err_d_m,
        o.vel_err_n_mps,
        o.vel_err_e_mps,
        o.vel_err_d_mps,
        o.att_err_roll_deg,
        o.att_err_pitch_deg,
        o.att_err_yaw_deg,
    ]
}

/// The built-in coordinated turn (turning in place: the external truth starts at rest, so
/// the turn's speed is 0; its rate is 3 °/s plus the Earth rate), all study error sources
/// on, against the same turn's perfect samples fed one IMU sample at a time through the
/// inputs. The truth and the INS are the same mechanization fed the same samples, so they
/// agree to the last bits but for one thing: the rate inputs are in °/s, and rad → ° → rad
/// changes a rate by up to an ulp (≈ 1e-20 rad/s here); through 20 s of the 3 °/s turn that
/// moves the errors by at most ~1e-15 m. The bound asserted is 1e-12 m (and 1e-12 m/s, deg).
#[test]
fn the_built_in_turn_is_reproduced_through_the_truth_inputs() {
    let p = Parameters {
        truth_trajectory: 1,
        turn_speed_mps: 0.0,
        turn_rate_dps: 3.0,
        seed: 7,
        ..Parameters::default()
    };
    let mut built_in = Simulation::new(&p).expect("valid");
    let ext = Parameters {
        truth_from_inputs: true,
        ..p.clone()
    };
    let mut external = Simulation::new(&ext).expect("valid");
    let cfg = ModelConfig::new(&p).expect("valid");
    let mut turn = CoordinatedTurn::new(&cfg, 0.0, 3f64.to_radians(), 0.0);
    let n = 2000;
    let mut worst = 0.0f64;
    let mut moved = 0.0f64;
    for k in 1..=n {
        let s = turn.next_sample(cfg.dt_s);
        let w = s.w_ib_b_rps.map(f64::to_degrees);
        external.set_inputs(&Inputs {
            truth_fx_mps2: s.f_b_mps2.x,
            truth_fy_mps2: s.f_b_mps2.y,
            truth_fz_mps2: s.f_b_mps2.z,
            truth_wx_dps: w.x,
            truth_wy_dps: w.y,
            truth_wz_dps: w.z,
            ..Inputs::default()
        });
        let t = k as f64 * cfg.dt_s;
        built_in.advance_to(t).expect("advance");
        external.advance_to(t).expect("advance");
        let (a, b) = (errors(&built_in.outputs()), errors(&external.outputs()));
        for (x, y) in a.iter().zip(&b) {
            worst = worst.max((x - y).abs());
        }
        moved = moved.max(a[8].abs());
    }
    assert!(
        worst <= 1e-12,
        "built-in turn vs the same turn through the inputs: worst difference {worst:e}"
    );
    // The comparison is not of two zeros: the turn's yaw error is well away from 0.
    assert!(moved > 1e-3, "yaw error never left 0: {moved}");
    println!("worst |built-in − inputs| over 20 s: {worst:e} (yaw error up to {moved:.4}°)");
}

/// A body at rest that yaws at r °/s (true rate input), the gyro scale factor its only error
/// source: the yaw error grows as s_z · r · t with the run's drawn z scale factor s_z, so
/// over 10 s it moves by s_z · r · 10 s against the same run with r = 0. Predicted from the
/// drawn matrix (`Run::imu_errors`), measured through the attitude output, within 1 %
/// (second order: s_z² and the Earth-rate cross terms).
#[test]
fn a_true_yaw_rate_changes_the_attitude_error_as_the_scale_factor_predicts() {
    let p = Parameters {
        truth_from_inputs: true,
        seed: 3,
        init_pos_sigma_m: 0.0,
        init_vel_sigma_h_mps: 0.0,
        init_vel_sigma_v_mps: 0.0,
        init_roll_sigma_deg: 0.0,
        init_pitch_sigma_deg: 0.0,
        init_yaw_sigma_deg: 0.0,
        gyro_gm_drive_dps: 0.0,
        gyro_white_dps: 0.0,
        accel_gm_drive_g: 0.0,
        accel_white_g: 0.0,
        gyro_scale_sigma_ppm: 1000.0,
        ..Parameters::default()
    };
    let t = 10.0;
    let yaw_error = |rate_dps: f64| {
        let mut sim = Simulation::new(&p).expect("valid");
        let cfg = ModelConfig::new(&p).expect("valid");
        let rest = inscoast::mechanization::stationary_sample(
            cfg.lat0_rad,
            cfg.height0_m,
            &nalgebra::UnitQuaternion::identity(),
            &Default::default(),
        );
        let w = rest.w_ib_b_rps.map(f64::to_degrees);
        sim.set_inputs(&Inputs {
            truth_fx_mps2: rest.f_b_mps2.x,
            truth_fy_mps2: rest.f_b_mps2.y,
            truth_fz_mps2: rest.f_b_mps2.z,
            truth_wx_dps: w.x,
            truth_wy_dps: w.y,
            truth_wz_dps: w.z + rate_dps,
            ..Inputs::default()
        });
        sim.advance_to(t).expect("advance");
        let s_z = sim.run().imu_errors().gyro.matrix[(2, 2)];
        (sim.outputs().att_err_yaw_deg, s_z)
    };
    let (base, s_z) = yaw_error(0.0);
    for r in [5.0, -10.0] {
        let (yaw, _) = yaw_error(r);
        let predicted = s_z * r * t;
        let measured = yaw - base;
        assert!(
            predicted.abs() > 1e-3,
            "the drawn scale factor {s_z:e} is too small to test"
        );
        assert!(
            (measured / predicted - 1.0).abs() < 0.01,
            "r = {r} °/s: yaw error moved {measured:.6}°, predicted s_z·r·t = {predicted:.6}° (s_z = {s_z:e})"
        );
        println!("r = {r} °/s: yaw error moved {measured:.6}°, predicted {predicted:.6}°");
    }
}
