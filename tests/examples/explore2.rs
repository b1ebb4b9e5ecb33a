use inscoast::*;
use inscoast::earth::{Terms, gravity_ned_mps2, meridian_radius_m, transverse_radius_m};
use inscoast::mechanization::Defect;
use inscoast_verification::mc::*;
use nalgebra::Vector3;

fn main() {
    for lat in [0.0, 48.08133333333333] {
        let mut p = Parameters::default();
        p.latitude_deg = lat; p.height_m = 0.0;
        let terms = Terms { gravity_height_correction: false, ..Terms::default() };
        let (s, c) = lat.to_radians().sin_cos();
        let g = gravity_ned_mps2(s, c, 0.0, true).z;
        let wn = (g / meridian_radius_m(s)).sqrt();
        let we = (g / transverse_radius_m(s)).sqrt();
        let fouc = 7.292115e-5 * s;
        println!("=== lat {lat}: wn {wn} we {we}");
        let d = |pos: [f64; 3], vel: [f64; 3], att: [f64; 3], pp: &Parameters, src: &[Source]| {
            let mut pp = pp.clone(); pp.latitude_deg = lat; pp.height_m = 0.0;
            let cfg = config_with(&pp, src, terms, Defect::None);
            let mut r = Run::with_initial_errors(cfg.clone(), 0, Vector3::from(pos), Vector3::from(vel), Vector3::from(att));
            let mut out = vec![];
            for _k in 0..60 { r.step_n(6000); out.push((r.time_s(), r.errors().pos_ned_m)); }
            out
        };
        // predictions in the axis of the error (N or E)
        let cases: Vec<(&str, Vec<(f64, Vector3<f64>)>, Box<dyn Fn(f64) -> Vector3<f64>>)> = vec![
            ("velN 0.1", d([0.0;3],[0.1,0.0,0.0],[0.0;3],&p,&[]), Box::new(move |t: f64| Vector3::new(0.1*(wn*t).sin()/wn, 0.0, 0.0))),
            ("velE 0.1", d([0.0;3],[0.0,0.1,0.0],[0.0;3],&p,&[]), Box::new(move |t: f64| Vector3::new(0.0, 0.1*(we*t).sin()/we, 0.0))),
            ("roll 1mrad", d([0.0;3],[0.0;3],[1e-3,0.0,0.0],&p,&[]), Box::new(move |t: f64| Vector3::new(0.0, g*1e-3*(1.0-(we*t).cos())/(we*we), 0.0))),
            ("pitch 1mrad", d([0.0;3],[0.0;3],[0.0,1e-3,0.0],&p,&[]), Box::new(move |t: f64| Vector3::new(-g*1e-3*(1.0-(wn*t).cos())/(wn*wn), 0.0, 0.0))),
            ("accx 1mg", { let mut q = p.clone(); q.accel_bias_x_g = 1e-3; d([0.0;3],[0.0;3],[0.0;3],&q,&[Source::AccelConstBias]) }, Box::new(move |t: f64| Vector3::new(9.80665e-3*(1.0-(wn*t).cos())/(wn*wn), 0.0, 0.0))),
            ("accy 1mg", { let mut q = p.clone(); q.accel_bias_y_g = 1e-3; d([0.0;3],[0.0;3],[0.0;3],&q,&[Source::AccelConstBias]) }, Box::new(move |t: f64| Vector3::new(0.0, 9.80665e-3*(1.0-(we*t).cos())/(we*we), 0.0))),
            ("gyrox 0.01", { let mut q = p.clone(); q.gyro_bias_x_dps = 0.01; d([0.0;3],[0.0;3],[0.0;3],&q,&[Source::GyroConstBias]) }, Box::new(move |t: f64| Vector3::new(0.0, g/(we*we)*0.01f64.to_radians()*(t-(we*t).sin()/we), 0.0))),
            ("gyroy 0.01", { let mut q = p.clone(); q.gyro_bias_y_dps = 0.01; d([0.0;3],[0.0;3],[0.0;3],&q,&[Source::GyroConstBias]) }, Box::new(move |t: f64| Vector3::new(-g/(wn*wn)*0.01f64.to_radians()*(t-(wn*t).sin()/wn), 0.0, 0.0))),
            ("posN 1", d([1.0,0.0,0.0],[0.0;3],[0.0;3],&p,&[]), Box::new(move |_t: f64| Vector3::new(1.0, 0.0, 0.0))),
            ("posE 1", d([0.0,1.0,0.0],[0.0;3],[0.0;3],&p,&[]), Box::new(move |_t: f64| Vector3::new(0.0, 1.0, 0.0))),
        ];
        for (name, got, pred) in &cases {
            let mut maxp: f64 = 0.0; let mut worst: f64 = 0.0; let mut worst_rot: f64 = 0.0; let mut worst_mag: f64 = 0.0;
            for (t, e) in got {
                let pr = pred(*t);
                let ph = Vector3::new(pr.x, pr.y, 0.0);
                maxp = maxp.max(ph.norm());
                let eh = Vector3::new(e.x, e.y, 0.0);
                worst = worst.max((eh - ph).norm() / maxp);
                let a = fouc * t; // rotate N->E by a
                let rot = Vector3::new(ph.x * a.cos() - ph.y * a.sin(), ph.x * a.sin() + ph.y * a.cos(), 0.0);
                worst_rot = worst_rot.max((eh - rot).norm() / maxp);
                worst_mag = worst_mag.max((eh.norm() - ph.norm()).abs() / maxp);
            }
            let last = got.last().unwrap().1;
            println!("{name:12} plain {worst:.4} foucault {worst_rot:.4} magnitude {worst_mag:.4}  final {:.3} {:.3} {:.3} pred {:?}", last.x, last.y, last.z, pred(3600.0).as_slice());
        }
    }
}
