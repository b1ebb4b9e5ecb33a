//! The coast time at an integrity risk, read off a P_by series of [`Estimate`]s: where the
//! estimate and the bounds of its pointwise interval first reach the risk (linear
//! interpolation between estimate times).

use super::estimate::Estimate;
use crate::campaign::Axis;
use crate::math;
use serde::{Deserialize, Serialize};

/// The coast time at an integrity risk: the longest time at which P_by(L, t) ≤ `risk`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoastTime {
    /// Which error the limit bounds.
    pub axis: Axis,
    /// The alert limit (m).
    pub limit_m: f64,
    /// The integrity risk (probability) the coast time is read at.
    pub risk: f64,
    /// Point estimate (s); `None`: the risk is not reached by the last time (the coast time
    /// is at least that long).
    pub time_s: Option<f64>,
    /// From the upper bound of the pointwise interval of P_by (earliest plausible time).
    pub time_lo_s: Option<f64>,
    /// From the lower bound (latest plausible time).
    pub time_hi_s: Option<f64>,
}

/// The time at which the non-decreasing curve `p(t)` first exceeds `risk`, by log-linear
/// interpolation between the grid times (0 when it already exceeds at the first time;
/// `None` when it never does). Where the curve is 0 at the grid time before, the crossing
/// lies somewhere in that interval: its start, or its end when `late`.
fn crossing_time(t: &[f64], p: &[f64], risk: f64, late: bool) -> Option<f64> {
    let j = p.iter().position(|&x| x > risk)?;
    if j == 0 {
        return Some(0.0);
    }
    let (p0, p1) = (p[j - 1], p[j]);
    if p0 <= 0.0 {
        return Some(if late { t[j] } else { t[j - 1] });
    }
    let f = (math::log(risk) - math::log(p0)) / (math::log(p1) - math::log(p0));
    Some(t[j - 1] + f.clamp(0.0, 1.0) * (t[j] - t[j - 1]))
}

/// The coast time at `risk` from a P_by series (time order), with the interval from the
/// pointwise p̂ ± z·se bounds (each made non-decreasing by a running maximum, as P_by is).
pub fn coast_time_at_risk(series: &[Estimate], risk: f64, z: f64) -> CoastTime {
    let t: Vec<f64> = series.iter().map(|e| e.time_s).collect();
    let mono = |v: Vec<f64>| -> Vec<f64> {
        let mut m = 0.0f64;
        v.into_iter()
            .map(|x| {
                m = m.max(x);
                m
            })
            .collect()
    };
    let p = mono(series.iter().map(|e| e.p).collect());
    let hi = mono(series.iter().map(|e| e.interval(z).1).collect());
    let lo = mono(series.iter().map(|e| e.interval(z).0).collect());
    let (axis, limit_m) = series
        .first()
        .map_or((Axis::Horizontal, f64::NAN), |e| (e.axis, e.limit_m));
    let time_s = crossing_time(&t, &p, risk, false);
    let order = |a: Option<f64>, b: Option<f64>, f: fn(f64, f64) -> f64| match (a, b) {
        (Some(a), Some(b)) => Some(f(a, b)),
        (a, None) => a,
        (None, b) => b,
    };
    // Interpolation can put a bound's crossing a hair past the estimate's: keep them ordered.
    let time_lo_s = order(crossing_time(&t, &hi, risk, false), time_s, f64::min);
    let time_hi_s = match (crossing_time(&t, &lo, risk, true), time_s) {
        (Some(a), Some(b)) => Some(a.max(b)),
        (a, _) => a,
    };
    CoastTime {
        axis,
        limit_m,
        risk,
        time_s,
        time_lo_s,
        time_hi_s,
    }
}
