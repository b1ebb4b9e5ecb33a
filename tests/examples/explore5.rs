use inscoast::*;
use inscoast_verification::{laws, mc::*};
fn main() {
    let p = Parameters::default();
    for s in [Source::AccelGaussMarkov, Source::GyroGaussMarkov, Source::AccelWhite, Source::GyroWhite] {
        let cfg = config(&p, &[s]);
        let times = [2.0, 5.0, 20.0];
        let n = 20000;
        let m = monte_carlo(&cfg, 100000, n, &times);
        for (k, &t) in times.iter().enumerate() {
            let mut line = format!("{} t={t}", s.name());
            for axis in 0..2 {
                let var = laws::position_variance(&p, s, axis, t).unwrap();
                let x = m.pos(k, axis);
                let ms = x.iter().map(|e| e * e).sum::<f64>() / n as f64;
                line += &format!("  ax{axis} ratio {:.4}", ms / var);
            }
            println!("{line}  (sd {:.4})", (2.0 / n as f64).sqrt());
        }
    }
}
