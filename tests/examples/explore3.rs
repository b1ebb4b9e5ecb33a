use inscoast::*;
use inscoast_verification::linear::*;
use inscoast_verification::mc::*;
use nalgebra::Vector3;

fn main() {
    for (lat, h) in [(48.08133333333333, 1000.0), (0.0, 0.0)] {
    let mut p = Parameters::default();
    p.latitude_deg = lat; p.height_m = h;
    let lm = LinearModel::new(&p);
    println!("=== lat {lat} h {h}");
    for scale in [1.0, 0.01] {
    let z = Vector3::<f64>::zeros();
    let e = |i: usize, v: f64| { let mut x = Vector3::zeros(); x[i] = v; x };
    let mut cases = vec![];
    for i in 0..3 {
        cases.push((format!("pos{i}"), Case { d_pos_ned_m: e(i, 1.0*scale), ..Default::default() }));
        cases.push((format!("vel{i}"), Case { d_vel_ned_mps: e(i, 0.1*scale), ..Default::default() }));
        cases.push((format!("att{i}"), Case { d_att_rpy_rad: e(i, 1e-3*scale), ..Default::default() }));
        cases.push((format!("acc{i}"), Case { accel_bias_mps2: e(i, 1e-3*9.80665*scale), ..Default::default() }));
        cases.push((format!("gyr{i}"), Case { gyro_bias_rps: e(i, 0.01f64.to_radians()*scale), ..Default::default() }));
    }
    let times: Vec<f64> = (1..=60).map(|k| k as f64 * 60.0).collect();
    let times20: Vec<f64> = (1..=20).map(|k| k as f64).collect();
    for (name, c) in &cases {
        let mut pp = p.clone();
        for (i, n) in ["accel_bias_x_g", "accel_bias_y_g", "accel_bias_z_g"].iter().enumerate() { pp.set(n, Value::Real(c.accel_bias_mps2[i] / 9.80665)).unwrap(); }
        for (i, n) in ["gyro_bias_x_dps", "gyro_bias_y_dps", "gyro_bias_z_dps"].iter().enumerate() { pp.set(n, Value::Real(c.gyro_bias_rps[i].to_degrees())).unwrap(); }
        let cfg = config(&pp, &[Source::AccelConstBias, Source::GyroConstBias]);
        for (tt, label) in [(&times20, "20s"), (&times, "1h")] {
            let mut r = Run::with_initial_errors(cfg.clone(), 0, c.d_pos_ned_m, c.d_vel_ned_mps, c.d_att_rpy_rad);
            let got = record(&mut r, &cfg, tt);
            let pred = lm.position_errors(c, tt);
            let mut maxp: f64 = 0.0; let mut worst: f64 = 0.0; let mut worst_h: f64 = 0.0; let mut maxh: f64 = 0.0;
            for (g, pr) in got.iter().zip(&pred) {
                maxp = maxp.max(pr.norm());
                worst = worst.max((g.pos_ned_m - pr).norm() / maxp);
                let gh = Vector3::new(g.pos_ned_m.x, g.pos_ned_m.y, 0.0); let ph = Vector3::new(pr.x, pr.y, 0.0);
                maxh = maxh.max(ph.norm());
                worst_h = worst_h.max((gh - ph).norm() / maxh);
            }
            let last = got.last().unwrap().pos_ned_m; let lp = pred.last().unwrap();
            println!("s{scale} {name} {label}: worst {worst:.2e} worst_h {worst_h:.2e}  got {:.4e} {:.4e} {:.4e} pred {:.4e} {:.4e} {:.4e}", last.x, last.y, last.z, lp.x, lp.y, lp.z);
        }
    }
    let _ = z;
    }
    }
}
