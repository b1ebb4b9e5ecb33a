//! What each run observes while the engine steps it: its position error against the truth
//! (with the stationary truth's radii computed once) and which alert limits it has crossed,
//! plus the bounded record of its errors.

use super::*;
use crate::earth::LaneF64;
use crate::math;

/// Position error (m) N/E/D of the INS against the truth, bit-identical to
/// [`Run::errors`]`().pos_ned_m`, with the truth's radii computed once when it is stationary
/// (the campaign engine's runs and the FMU's reads).
#[derive(Debug, Clone)]
pub(crate) struct PositionError {
    fixed: Option<TruthScales>,
}

/// The truth's position and radii at one point: the position error of any INS point against
/// it by the expression of [`crate::run::NavErrors::between`], bit for bit. `T` is `f64` for
/// one run, or the lanes of a batch (the scales broadcast, built once for the stationary
/// truth). The engine and the integrity estimator both measure errors with it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TruthScales<T = f64> {
    lat: T,
    lon: T,
    h: T,
    rn_h: T,
    re_h: T,
    cos_lat: T,
}

impl TruthScales {
    #[inline]
    pub(crate) fn of(t: &NavState) -> Self {
        let s = math::sin(t.lat_rad);
        Self {
            lat: t.lat_rad,
            lon: t.lon_rad,
            h: t.height_m,
            rn_h: meridian_radius_m(s) + t.height_m,
            re_h: transverse_radius_m(s) + t.height_m,
            cos_lat: math::cos(t.lat_rad),
        }
    }

    /// Whether these are the scales of `t` (the same position, bit for bit).
    #[inline]
    pub(crate) fn is_of(&self, t: &NavState) -> bool {
        [self.lat, self.lon, self.h].map(f64::to_bits)
            == [t.lat_rad, t.lon_rad, t.height_m].map(f64::to_bits)
    }

    /// The scales in every lane of `T`.
    #[inline(always)]
    pub(super) fn lanes<T: LaneF64>(&self) -> TruthScales<T> {
        let c = T::splat;
        TruthScales {
            lat: c(self.lat),
            lon: c(self.lon),
            h: c(self.h),
            rn_h: c(self.rn_h),
            re_h: c(self.re_h),
            cos_lat: c(self.cos_lat),
        }
    }
}

impl<T: LaneF64> TruthScales<T> {
    /// The same expression, in the same order, as [`crate::run::NavErrors::between`]; in
    /// lanes, the same operations in every lane, so the same bits as one run.
    #[inline(always)]
    pub(crate) fn error_at(&self, lat_rad: T, lon_rad: T, height_m: T) -> [T; 3] {
        [
            (lat_rad - self.lat) * self.rn_h,
            (lon_rad - self.lon) * self.re_h * self.cos_lat,
            -(height_m - self.h),
        ]
    }
}

impl PositionError {
    pub(crate) fn new(cfg: &ModelConfig, truth: &NavState) -> Self {
        let fixed =
            matches!(cfg.trajectory, Trajectory::Stationary).then(|| TruthScales::of(truth));
        Self { fixed }
    }

    /// The stationary truth's scales in the lanes of `T` (`None` for a moving truth: see
    /// [`PositionError::lanes_at`]).
    #[inline(always)]
    pub(super) fn fixed_lanes<T: LaneF64>(&self) -> Option<TruthScales<T>> {
        self.fixed.map(|s| s.lanes())
    }

    /// The truth's scales at `truth` in the lanes of `T`: `fixed` (from
    /// [`PositionError::fixed_lanes`]) when the truth is stationary, else computed now.
    #[inline(always)]
    pub(super) fn lanes_at<T: LaneF64>(
        fixed: Option<&TruthScales<T>>,
        truth: &NavState,
    ) -> TruthScales<T> {
        match fixed {
            Some(s) => *s,
            None => TruthScales::of(truth).lanes(),
        }
    }

    #[inline]
    pub(crate) fn error(&self, truth: &NavState, ins: &NavState) -> [f64; 3] {
        self.error_at(truth, ins.lat_rad, ins.lon_rad, ins.height_m)
    }

    #[inline]
    pub(super) fn error_at(
        &self,
        truth: &NavState,
        lat_rad: f64,
        lon_rad: f64,
        height_m: f64,
    ) -> [f64; 3] {
        // The fixed scales only while the truth is where they were formed (a restored
        // state could hold another point).
        match &self.fixed {
            Some(s) if s.is_of(truth) => s.error_at(lat_rad, lon_rad, height_m),
            _ => TruthScales::of(truth).error_at(lat_rad, lon_rad, height_m),
        }
    }
}

/// Per-run tracker of which limits have been crossed (limits sorted ascending, squared).
pub(super) struct Limits {
    /// (limit, limit², index into the crossing list), ascending.
    pub(super) sorted: Vec<(f64, f64, usize)>,
    pub(super) next: usize,
    /// l²·(1 − 10⁻¹²) of the next limit (∞ when all are crossed): the per-sample test.
    pub(super) next_l2: f64,
}

impl Limits {
    pub(super) fn new(limits: &[f64], offset: usize) -> Self {
        let mut sorted: Vec<_> = limits
            .iter()
            .enumerate()
            .map(|(i, &l)| (l, l * l, i + offset))
            .collect();
        sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut l = Self {
            sorted,
            next: 0,
            next_l2: f64::INFINITY,
        };
        l.set_next_l2();
        l
    }

    pub(super) fn set_next_l2(&mut self) {
        self.next_l2 = self
            .sorted
            .get(self.next)
            .map_or(f64::INFINITY, |&(_, l2, _)| l2 * (1.0 - 1e-12));
    }

    /// Records in `hits` every limit newly exceeded by a magnitude whose square is `m2` and
    /// value `exact()` (computed only near a limit, so that "exceeds" means exactly
    /// `magnitude > limit` as the FMU's latches test it).
    #[inline]
    pub(super) fn check(&mut self, m2: f64, exact: impl Fn() -> f64, mut hit: impl FnMut(usize)) {
        if m2 < self.next_l2 {
            return;
        }
        while let Some(&(l, l2, idx)) = self.sorted.get(self.next) {
            if m2 < l2 * (1.0 - 1e-12) || exact() <= l {
                break;
            }
            hit(idx);
            self.next += 1;
        }
        self.set_next_l2();
    }
}

/// What one run of a chunk tracks while it is stepped.
pub(super) struct RunTracker {
    pub(super) run: u64,
    pub(super) horizontal: Limits,
    pub(super) vertical: Limits,
    pub(super) record: bool,
    pub(super) rec_h: Vec<f64>,
    pub(super) rec_d: Vec<f64>,
    /// The run's latest N/E/D position error (m).
    pub(super) e: [f64; 3],
}
