use inscoast::*;
use std::sync::Arc;
fn main() {
    let mut p = Parameters::default();
    let cfg = Arc::new(ModelConfig::new(&p).unwrap());
    let n = 1000;
    let mut sum = 0.0; let mut mx: f64 = 0.0;
    let t0 = std::time::Instant::now();
    for i in 0..n { let mut r = Run::new(cfg.clone(), i); r.step_n(2000); let h = r.errors().horizontal_m(); sum += h; mx = mx.max(h); }
    println!("all: mean {} max {} ({:?})", sum / n as f64, mx, t0.elapsed());
    for (name, only) in [("gyro", vec![Source::GyroGaussMarkov, Source::GyroWhite]), ("accel", vec![Source::AccelGaussMarkov, Source::AccelWhite]), ("att", vec![Source::InitAttitude]), ("vel", vec![Source::InitVelocity]), ("pos", vec![Source::InitPosition])] {
        let cfg = Arc::new(ModelConfig::with_options(&p, SourceSet::of(&only), Default::default(), Default::default()).unwrap());
        let mut sum = 0.0; let mut mx: f64 = 0.0;
        for i in 0..n { let mut r = Run::new(cfg.clone(), i); r.step_n(2000); let h = r.errors().horizontal_m(); sum += h; mx = mx.max(h); }
        println!("{name}: mean {} max {}", sum / n as f64, mx);
    }
    // turn
    p.truth_trajectory = 1;
    let cfg = Arc::new(ModelConfig::with_options(&p, SourceSet::NONE, Default::default(), Default::default()).unwrap());
    let mut r = Run::new(cfg.clone(), 0);
    for k in 0..360 { r.step_n(1000); if k % 36 == 35 {
        let (ts, refst) = match r.truth() { inscoast::truth::Truth::Turn { turn, state } => (*state, turn.state()), _ => unreachable!() };
        let e = NavErrors::between(&ts, &refst);
        println!("t={} truth-vs-ref pos {:?} vel {:?} att {:?}; ins-vs-truth {:?}", r.time_s(), e.pos_ned_m.as_slice(), e.vel_ned_mps.as_slice(), e.att_rpy_rad.as_slice(), r.errors().pos_ned_m.as_slice());
    }}
}
