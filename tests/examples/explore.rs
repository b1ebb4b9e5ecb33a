use inscoast::*;
use inscoast::earth::Terms;
use inscoast::mechanization::Defect;
use inscoast_verification::mc::*;
use nalgebra::Vector3;
use std::sync::Arc;

fn main() {
    let p = Parameters::default();
    // cost
    let cfg = config(&p, &[Source::InitVelocity]);
    let t0 = std::time::Instant::now();
    let mut r = Run::new(cfg.clone(), 0);
    r.step_n(200_000);
    println!("stationary per sample {:?}", t0.elapsed() / 200_000);
    let cfg_all = Arc::new(ModelConfig::new(&p).unwrap());
    let t0 = std::time::Instant::now();
    let mut r = Run::new(cfg_all.clone(), 0);
    r.step_n(200_000);
    println!("all sources per sample {:?}", t0.elapsed() / 200_000);
    // integrator stationary
    let cfg0 = config(&p, &[]);
    let mut r = Run::new(cfg0.clone(), 0);
    r.step_n(2000);
    println!("stationary none 20s {:?}", r.errors());
    r.step_n(360_000 - 2000);
    println!("stationary none 1h {:?}", r.errors());
    // turn
    let mut pt = p.clone();
    pt.truth_trajectory = 1;
    let cfgt = config(&pt, &[]);
    let mut r = Run::new(cfgt.clone(), 0);
    let t0 = std::time::Instant::now();
    for k in 1..=3600 {
        r.step_n(100);
        if [1, 2, 5, 10, 20, 60, 300, 600, 1200, 1800, 2400, 3000, 3600].contains(&k) {
            let (ts, refst) = match r.truth() { truth::Truth::Turn { turn, state } => (*state, turn.state()), _ => unreachable!() };
            let e = NavErrors::between(&ts, &refst);
            println!("turn t={} truth-vs-ref pos {:.3e} {:.3e} {:.3e} vel {:.3e} {:.3e} {:.3e} att {:.2e} {:.2e} {:.2e}", r.time_s(), e.pos_ned_m.x, e.pos_ned_m.y, e.pos_ned_m.z, e.vel_ned_mps.x, e.vel_ned_mps.y, e.vel_ned_mps.z, e.att_rpy_rad.x, e.att_rpy_rad.y, e.att_rpy_rad.z);
        }
    }
    println!("turn per sample {:?}", t0.elapsed() / 360_000);
    // deterministic
    let d = |pos: [f64; 3], vel: [f64; 3], att: [f64; 3], pp: &Parameters, src: &[Source], t: f64| {
        let cfg = config(pp, src);
        let mut r = Run::with_initial_errors(cfg.clone(), 0, Vector3::from(pos), Vector3::from(vel), Vector3::from(att));
        r.step_n(samples_at(&cfg, t));
        r.errors().pos_ned_m
    };
    let g = 9.805897;
    for t in [20.0, 3600.0] {
        println!("--- t = {t}");
        println!("pos N 1m: {:?}", d([1.0, 0.0, 0.0], [0.0; 3], [0.0; 3], &p, &[], t).as_slice());
        println!("pos D 1m: {:?}", d([0.0, 0.0, 1.0], [0.0; 3], [0.0; 3], &p, &[], t).as_slice());
        println!("vel N 0.1: {:?} cf {}", d([0.0; 3], [0.1, 0.0, 0.0], [0.0; 3], &p, &[], t).as_slice(), 0.1 * t);
        println!("vel E 0.1: {:?}", d([0.0; 3], [0.0, 0.1, 0.0], [0.0; 3], &p, &[], t).as_slice());
        println!("vel D 0.1: {:?}", d([0.0; 3], [0.0, 0.0, 0.1], [0.0; 3], &p, &[], t).as_slice());
        println!("roll 1mrad: {:?} cf {}", d([0.0; 3], [0.0; 3], [1e-3, 0.0, 0.0], &p, &[], t).as_slice(), 0.5 * g * 1e-3 * t * t);
        println!("pitch 1mrad: {:?}", d([0.0; 3], [0.0; 3], [0.0, 1e-3, 0.0], &p, &[], t).as_slice());
        println!("yaw 1mrad: {:?}", d([0.0; 3], [0.0; 3], [0.0, 0.0, 1e-3], &p, &[], t).as_slice());
        let mut pb = p.clone(); pb.accel_bias_x_g = 1e-3;
        println!("accel x 1mg: {:?} cf {}", d([0.0; 3], [0.0; 3], [0.0; 3], &pb, &[Source::AccelConstBias], t).as_slice(), 0.5*9.80665e-3*t*t);
        let mut pb = p.clone(); pb.accel_bias_z_g = 1e-3;
        println!("accel z 1mg: {:?}", d([0.0; 3], [0.0; 3], [0.0; 3], &pb, &[Source::AccelConstBias], t).as_slice());
        let mut pb = p.clone(); pb.gyro_bias_x_dps = 0.01;
        println!("gyro x 0.01dps: {:?} cf {}", d([0.0; 3], [0.0; 3], [0.0; 3], &pb, &[Source::GyroConstBias], t).as_slice(), g*0.01f64.to_radians()*t*t*t/6.0);
        let mut pb = p.clone(); pb.gyro_bias_z_dps = 0.01;
        println!("gyro z 0.01dps: {:?}", d([0.0; 3], [0.0; 3], [0.0; 3], &pb, &[Source::GyroConstBias], t).as_slice());
    }
    let _ = (Terms::default(), Defect::None);
}
