//! Mechanization terms: drop one Earth-model term in the INS only and show the error it
//! leaves against its first-order prediction.

use crate::Verdict;
use crate::laws::Site;
use crate::mc::{config_with, samples_at};
use inscoast::earth::Terms;
use inscoast::mutation::Defect;
use inscoast::{Parameters, Run};
use nalgebra::Vector3;

// Mechanization terms: drop one in the INS only and show the error it leaves.

/// Which Earth-model term is dropped from the INS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Term {
    Coriolis,
    TransportRate,
    GravityHeightCorrection,
}

impl Term {
    pub fn terms_without(self) -> Terms {
        let mut t = Terms::default();
        match self {
            Term::Coriolis => t.coriolis = false,
            Term::TransportRate => t.transport_rate = false,
            Term::GravityHeightCorrection => t.gravity_height_correction = false,
        }
        t
    }
}

/// First-order position error (N, E, D) at `t_s` of an INS that omits `term`, along the
/// coordinated-turn truth of `p` (stationary if `p.truth_trajectory == 0`), from the size
/// of the term alone: δv̇ = (missing acceleration) + ψ × f, ψ̇ = (missing frame rate),
/// integrated with 1 ms steps. The INS lacking −2ω_ie × v accelerates by +2ω_ie × v;
/// lacking ω_en it accelerates by +ω_en × v and its frame falls behind by ψ̇ = +ω_en; with
/// the ellipsoid gravity it feels Δg = γ(0) − γ(h) more.
pub fn dropped_term_prediction(p: &Parameters, term: Term, t_s: f64) -> (Vector3<f64>, f64) {
    use inscoast::earth::{Local, earth_rate_ned_rps};
    let site = Site::of(p);
    let (speed, rate, h0) = if p.truth_trajectory == 1 {
        (
            p.turn_speed_mps,
            p.turn_rate_dps.to_radians(),
            p.turn_heading_deg.to_radians(),
        )
    } else {
        (0.0, 0.0, 0.0)
    };
    let full = Local::new(site.lat_rad, site.height_m, &Terms::default());
    let ellipsoid = Local::new(
        site.lat_rad,
        site.height_m,
        &Term::GravityHeightCorrection.terms_without(),
    );
    let w_ie = earth_rate_ned_rps(site.lat_rad.sin(), site.lat_rad.cos());
    let vel = |t: f64| {
        let (s, c) = (h0 + rate * t).sin_cos();
        Vector3::new(speed * c, speed * s, 0.0)
    };
    let force = |t: f64| {
        let v = vel(t);
        let (s, c) = (h0 + rate * t).sin_cos();
        let v_dot = Vector3::new(-s, c, 0.0) * (speed * rate);
        v_dot + (2.0 * w_ie + full.transport_rate(&v)).cross(&v) - full.gravity_ned_mps2
    };
    let h = 1e-3;
    let steps = (t_s / h).round() as usize;
    let (mut dr, mut dv, mut psi) = (
        Vector3::zeros(),
        Vector3::<f64>::zeros(),
        Vector3::<f64>::zeros(),
    );
    let mut max_term = 0.0f64;
    for i in 0..steps {
        let t = (i as f64 + 0.5) * h;
        let v = vel(t);
        let (acc, rate_err) = match term {
            Term::Coriolis => (2.0 * w_ie.cross(&v), Vector3::zeros()),
            Term::TransportRate => {
                let w_en = full.transport_rate(&v);
                (w_en.cross(&v), w_en)
            }
            Term::GravityHeightCorrection => (
                ellipsoid.gravity_ned_mps2 - full.gravity_ned_mps2,
                Vector3::zeros(),
            ),
        };
        max_term = max_term.max(acc.norm().max(rate_err.norm() * site.g_mps2));
        let a = acc + psi.cross(&force(t));
        dr += h * (dv + 0.5 * h * a);
        dv += h * a;
        psi += h * rate_err;
    }
    (dr, max_term)
}

/// Dropping `term` from the INS (the truth keeps the full Earth model) leaves an error
/// of the size the term predicts: within 10 % of the first-order prediction at 20 s and
/// larger than 1000× the 1e-6 m the full model keeps (see [`perfect_sensors`]). Coriolis
/// and transport rate need motion: the coordinated turn; the height correction acts at
/// rest at 1000 m. No α: deterministic.
pub fn dropped_term(p: &Parameters, term: Term) -> Verdict {
    let mut q = p.clone();
    q.truth_trajectory = if term == Term::GravityHeightCorrection {
        0
    } else {
        1
    };
    let mut v = Verdict::new(format!("INS without {term:?}"));
    let t = 20.0;
    let cfg = config_with(&q, &[], term.terms_without(), Defect::None);
    let mut run = Run::new(cfg.clone(), 0);
    run.step_n(samples_at(&cfg, t));
    let got = run.errors().pos_ned_m;
    let (pred, size) = dropped_term_prediction(&q, term, t);
    v.note(format!(
        "term size {size:.3e} m/s² (½·size·t² = {:.3e} m at {t} s); predicted error {:.4e} {:.4e} {:.4e} m, measured {:.4e} {:.4e} {:.4e} m",
        0.5 * size * t * t, pred.x, pred.y, pred.z, got.x, got.y, got.z
    ));
    let rel = (got - pred).norm() / pred.norm();
    v.check(
        rel <= 0.1,
        format!(
            "measured within 10 % of the first-order prediction: {:.2} %",
            100.0 * rel
        ),
    );
    v.check(
        got.norm() >= 1e-3,
        format!(
            "|error| = {:.3e} m ≥ 1e-3 m = 1000 × the full model's bound",
            got.norm()
        ),
    );
    v
}
