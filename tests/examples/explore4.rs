use inscoast::*;
use inscoast_verification::laws::Site;
use inscoast_verification::mc::*;
use nalgebra::Vector3;

fn main() {
    for (lat, h) in [(0.0, 0.0), (48.08133333333333, 1000.0)] {
    let mut p = Parameters::default();
    p.latitude_deg = lat; p.height_m = h;
    let site = Site::of(&p);
    let g = site.g_mps2;
    let (wn, we) = (site.schuler_rps(0), site.schuler_rps(1));
    println!("=== lat {lat} h {h}");
    let e = |i: usize, v: f64| { let mut x = Vector3::zeros(); x[i] = v; x };
    // (name, pos, vel, att, acc, gyr, axis, predicted on axis)
    let s = 0.01;
    let cases: Vec<(&str, Vector3<f64>, Vector3<f64>, Vector3<f64>, Vector3<f64>, Vector3<f64>, usize, Box<dyn Fn(f64) -> f64>)> = vec![
        ("posN", e(0, s), e(0,0.0), e(0,0.0), e(0,0.0), e(0,0.0), 0, Box::new(move |_| s)),
        ("posE", e(1, s), e(0,0.0), e(0,0.0), e(0,0.0), e(0,0.0), 1, Box::new(move |_| s)),
        ("velN", e(0,0.0), e(0, 0.1*s), e(0,0.0), e(0,0.0), e(0,0.0), 0, Box::new(move |t: f64| 0.1*s*(wn*t).sin()/wn)),
        ("velE", e(0,0.0), e(1, 0.1*s), e(0,0.0), e(0,0.0), e(0,0.0), 1, Box::new(move |t: f64| 0.1*s*(we*t).sin()/we)),
        ("roll", e(0,0.0), e(0,0.0), e(0, 1e-3*s), e(0,0.0), e(0,0.0), 1, Box::new(move |t: f64| g*1e-3*s*(1.0-(we*t).cos())/(we*we))),
        ("pitch", e(0,0.0), e(0,0.0), e(1, 1e-3*s), e(0,0.0), e(0,0.0), 0, Box::new(move |t: f64| -g*1e-3*s*(1.0-(wn*t).cos())/(wn*wn))),
        ("accx", e(0,0.0), e(0,0.0), e(0,0.0), e(0, 1e-3*9.80665*s), e(0,0.0), 0, Box::new(move |t: f64| 1e-3*9.80665*s*(1.0-(wn*t).cos())/(wn*wn))),
        ("accy", e(0,0.0), e(0,0.0), e(0,0.0), e(1, 1e-3*9.80665*s), e(0,0.0), 1, Box::new(move |t: f64| 1e-3*9.80665*s*(1.0-(we*t).cos())/(we*we))),
        ("gyrx", e(0,0.0), e(0,0.0), e(0,0.0), e(0,0.0), e(0, 0.01f64.to_radians()*s), 1, Box::new(move |t: f64| g/(we*we)*0.01f64.to_radians()*s*(t-(we*t).sin()/we))),
        ("gyry", e(0,0.0), e(0,0.0), e(0,0.0), e(0,0.0), e(1, 0.01f64.to_radians()*s), 0, Box::new(move |t: f64| -g/(wn*wn)*0.01f64.to_radians()*s*(t-(wn*t).sin()/wn))),
    ];
    let times: Vec<f64> = (1..=120).map(|k| k as f64 * 30.0).collect();
    for (name, dp, dv, da, ba, bg, axis, pred) in &cases {
        let mut pp = p.clone();
        for (i, n) in ["accel_bias_x_g", "accel_bias_y_g", "accel_bias_z_g"].iter().enumerate() { pp.set(n, Value::Real(ba[i] / 9.80665)).unwrap(); }
        for (i, n) in ["gyro_bias_x_dps", "gyro_bias_y_dps", "gyro_bias_z_dps"].iter().enumerate() { pp.set(n, Value::Real(bg[i].to_degrees())).unwrap(); }
        let cfg = config(&pp, &[Source::AccelConstBias, Source::GyroConstBias]);
        let mut r = Run::with_initial_errors(cfg.clone(), 0, *dp, *dv, *da);
        let got = record(&mut r, &cfg, &times);
        let mut maxp: f64 = 0.0; let mut worst_axis: f64 = 0.0; let mut worst_mag: f64 = 0.0;
        for (gg, &t) in got.iter().zip(&times) {
            let pr = pred(t); maxp = maxp.max(pr.abs());
            worst_axis = worst_axis.max((gg.pos_ned_m[*axis] - pr).abs() / maxp);
            worst_mag = worst_mag.max((gg.horizontal_m() - pr.abs()).abs() / maxp);
        }
        println!("{name:6} axis-component worst {worst_axis:.2e}  horizontal-magnitude worst {worst_mag:.2e}");
    }
    }
}
