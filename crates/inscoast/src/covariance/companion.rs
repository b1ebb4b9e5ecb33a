//! The covariance companion: the error mean and covariance of one set of sources, propagated
//! exactly along the truth with the model's F and Q (step by step, held over a grid
//! interval, or over long time-invariant spans by binary powers), re-initialised at GNSS
//! fixes, shared through the process-wide memo, saved and restored bit for bit.

use super::NavMoments;
use super::discretise::discretise;
use super::model::{Initial, Model, NAV_STATES, TruthPoint, midpoint};
use super::shared;
use super::transition::Transition;
use crate::config::ModelConfig;
use crate::mechanization::NavState;
use crate::source::SourceSet;
use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

/// What a memoised companion operation does.
#[derive(Clone, Copy)]
enum Op {
    /// One exact step, F held at the first truth point, ending at the second.
    Held = 1,
    /// A step with F held at the point, then the navigation states reset there.
    Reinitialise = 2,
}

fn step_key(op: Op, h_s: f64, a: &TruthPoint, b: &TruthPoint) -> shared::StepKey {
    let mut k = [0u64; 28];
    k[0] = op as u64;
    k[1] = h_s.to_bits();
    k[2..15].copy_from_slice(&a.bits());
    k[15..28].copy_from_slice(&b.bits());
    k
}

/// What a saved companion consists of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct Persistent {
    pub(super) model: Model,
    pub(super) time_s: f64,
    pub(super) p: DMatrix<f64>,
    pub(super) mean: DVector<f64>,
    /// The true point at `time_s` (mid-point rule, re-initialisation attitude).
    pub(super) last: TruthPoint,
}

/// Discretisations and work space; recomputed deterministically, so never saved.
#[derive(Debug, Clone, Default)]
pub(super) struct Cache {
    key: Option<(u64, TruthPoint)>,
    phi: Transition,
    qd: DMatrix<f64>,
    /// (Φ, Q_d) for 2^k IMU periods at `levels_key`, for long time-invariant advances.
    levels_key: Option<TruthPoint>,
    levels: Vec<(Transition, DMatrix<f64>)>,
    /// Scratch space of the products with Φ.
    work: Vec<f64>,
    /// The name of this state in the process-wide memo, when it is shared.
    pub(super) lineage: Option<shared::Lineage>,
    /// Memoisable steps this companion computed itself rather than took from the memo.
    computed: u64,
}

impl Persistent {
    /// Every bit the state's future depends on (the starting state's name in the memo).
    fn bits(&self) -> Vec<u64> {
        let m = &self.model;
        let mut out = vec![m.flags()];
        out.extend(
            [
                m.dt_s,
                m.gyro_tau_s,
                m.accel_tau_s,
                m.gyro_white_q2,
                m.accel_white_q2,
                m.gyro_gm_q2,
                m.accel_gm_q2,
                m.gyro_rrw_q2,
                m.accel_rrw_q2,
                self.time_s,
            ]
            .iter()
            .chain(m.init_pos_var_m2.iter())
            .chain(m.init_vel_var_m2ps2.iter())
            .chain(m.init_att_var_rad2.iter())
            .chain(self.p.iter())
            .chain(self.mean.iter())
            .map(|x| x.to_bits()),
        );
        out.extend(self.last.bits());
        out
    }
}

/// The longest coast (s) the companion is asked to cover: 24 h.
///
/// The vertical channel is unstable (e-folding time √(R/2g) ≈ 570 s), so the linearised
/// variance grows like e^(t/285 s) and overflows an f64 after about 55 h, after which σ and
/// the exceedance probability would be inf/NaN. Up to 24 h it stays finite for every
/// parameter set the table accepts (tested at the table's bounds). The linear model has
/// long stopped describing the real error by then (its vertical σ passes the Earth's
/// radius after about 2.5 h): the limit is one of the representation, not of use.
pub const HORIZON_S: f64 = 86_400.0;

/// Error mean and covariance of one set of sources, propagated along the truth.
///
/// Serialises its state (not its caches); equality compares the state.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "Persistent", into = "Persistent")]
pub struct Companion {
    pub(super) s: Persistent,
    pub(super) cache: Cache,
}

impl PartialEq for Companion {
    fn eq(&self, other: &Self) -> bool {
        self.s == other.s
    }
}

impl From<Companion> for Persistent {
    fn from(c: Companion) -> Self {
        c.s
    }
}

/// Why a saved companion state was refused on restore: a tampered or truncated blob, whose
/// matrices must not reach the matrix code (a shape mismatch there would panic).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompanionStateError {
    /// The covariance or mean does not have the size of the model's state vector.
    #[error("covariance companion: matrices {shape:?}/{mean_len} do not fit its {states} states")]
    Shape {
        /// Rows and columns of the saved covariance.
        shape: (usize, usize),
        /// Length of the saved mean.
        mean_len: usize,
        /// States of the saved model.
        states: usize,
    },
    /// The step (s) is not finite and positive, or the time (s) is not finite.
    #[error("covariance companion: step or time not finite and positive")]
    StepOrTime,
    /// The covariance or the mean holds a NaN or an infinity.
    #[error("covariance companion: non-finite covariance or mean")]
    NonFinite,
}

impl TryFrom<Persistent> for Companion {
    type Error = CompanionStateError;

    /// Refuses a state whose matrices do not fit its layout.
    fn try_from(s: Persistent) -> Result<Self, CompanionStateError> {
        let n = s.model.blocks.offsets().n;
        if s.p.shape() != (n, n) || s.mean.len() != n {
            return Err(CompanionStateError::Shape {
                shape: s.p.shape(),
                mean_len: s.mean.len(),
                states: n,
            });
        }
        if !(s.model.dt_s > 0.0 && s.model.dt_s.is_finite() && s.time_s.is_finite()) {
            return Err(CompanionStateError::StepOrTime);
        }
        if s.p.iter().chain(s.mean.iter()).any(|x| !x.is_finite()) {
            return Err(CompanionStateError::NonFinite);
        }
        Ok(Self {
            s,
            cache: Cache::default(),
        })
    }
}

/// P ← Φ P Φᵀ + Q_d, x̄ ← Φ x̄, in the fixed order of [`Transition`] (never a general
/// matrix product, whose kernel depends on the CPU).
fn apply(
    p: &mut DMatrix<f64>,
    mean: &mut DVector<f64>,
    phi: &Transition,
    qd: &DMatrix<f64>,
    work: &mut Vec<f64>,
) {
    phi.congruence_add(p, qd, work);
    if mean.iter().any(|&x| x != 0.0) {
        phi.apply_to(mean.as_mut_slice(), work);
    }
}

impl Companion {
    /// The companion of `cfg` restricted to `sources` (each also has to be active in `cfg`),
    /// at t = 0 with the initial covariance and mean.
    pub fn new(cfg: &ModelConfig, sources: SourceSet) -> Self {
        let Initial {
            model,
            p,
            mean,
            last,
        } = Model::initial(cfg, sources);
        let mut c = Self {
            s: Persistent {
                model,
                time_s: 0.0,
                p,
                mean,
                last,
            },
            cache: Cache::default(),
        };
        c.set_navigation_initial();
        c
    }

    /// Navigation block to its initial covariance (at the current true attitude), its mean
    /// to zero, and its cross terms with the sensor states to zero.
    fn set_navigation_initial(&mut self) {
        let q_nb = self.s.last.state.q_nb;
        let m = self.s.model;
        m.set_navigation_initial(&mut self.s.p, &mut self.s.mean, &q_nb);
    }

    /// Number of states carried (9 navigation states plus three per sensor block).
    pub fn state_dimension(&self) -> usize {
        self.s.p.nrows()
    }

    /// The full error covariance (state order in the module header).
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.s.p
    }

    /// The full error mean (non-zero only through deterministic biases).
    pub fn mean(&self) -> &DVector<f64> {
        &self.s.mean
    }

    /// Propagates over one step of `dt_s` along the true state `truth` (at the step's end)
    /// with true specific force `f_n_mps2` (NED, at the step's end). F is taken at the
    /// mid-point between the previous true point and this one. A `dt_s` that is not finite
    /// and positive propagates nothing.
    pub fn propagate(&mut self, dt_s: f64, truth: &NavState, f_n_mps2: &Vector3<f64>) {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return;
        }
        let end = TruthPoint {
            state: *truth,
            f_n_mps2: *f_n_mps2,
        };
        let mid = midpoint(&self.s.last, &end);
        self.cache.lineage = None;
        self.step_at(dt_s, &mid);
        self.s.last = end;
    }

    /// One exact step of `h_s` with F evaluated at `mid` (cached while `mid` and `h_s` repeat).
    pub(super) fn step_at(&mut self, h_s: f64, mid: &TruthPoint) {
        let key = (h_s.to_bits(), *mid);
        if self.cache.key != Some(key) {
            let (phi, qd) = discretise(&self.s.model.dynamics(mid), &self.s.model.noise(), h_s);
            self.cache.phi = Transition::new(&phi);
            self.cache.qd = qd;
            self.cache.key = Some(key);
        }
        let c = &mut self.cache;
        apply(&mut self.s.p, &mut self.s.mean, &c.phi, &c.qd, &mut c.work);
        self.s.time_s += h_s;
    }

    /// Advances by `duration_s` holding the truth at its last point (exact when F is
    /// constant, as for the stationary truth): whole IMU periods by binary powers of the
    /// period's (Φ, Q_d), the rest in one exact step.
    pub(super) fn advance_invariant(&mut self, duration_s: f64) {
        if !(duration_s > 0.0 && duration_s.is_finite()) {
            return;
        }
        self.cache.lineage = None;
        let dt = self.s.model.dt_s;
        let x = duration_s / dt;
        let r = crate::math::round(x);
        let (n, rem) = if (x - r).abs() <= 1e-9 * r.max(1.0) {
            (r as u64, 0.0)
        } else {
            (x.floor() as u64, duration_s - x.floor() * dt)
        };
        let here = self.s.last;
        if self.cache.levels_key != Some(here) {
            self.cache.levels.clear();
            self.cache.levels_key = Some(here);
        }
        let (mut m, mut k) = (n, 0usize);
        while m > 0 {
            if k == self.cache.levels.len() {
                let level = if k == 0 {
                    let (phi, qd) =
                        discretise(&self.s.model.dynamics(&here), &self.s.model.noise(), dt);
                    (Transition::new(&phi), qd)
                } else {
                    let c = &mut self.cache;
                    let (phi, q) = &c.levels[k - 1];
                    let mut q2 = q.clone();
                    phi.congruence_add(&mut q2, q, &mut c.work);
                    (phi.square(), q2)
                };
                self.cache.levels.push(level);
            }
            if m & 1 == 1 {
                let c = &mut self.cache;
                let (phi, q) = &c.levels[k];
                apply(&mut self.s.p, &mut self.s.mean, phi, q, &mut c.work);
            }
            m >>= 1;
            k += 1;
        }
        self.s.time_s += n as f64 * dt;
        if rem > 0.0 {
            self.step_at(rem, &here);
        }
    }

    /// One exact step of `h_s` (s) with F held at `mid`, ending at `end`, outside the memo
    /// (the analytic turn of [`super::predict`]).
    pub(super) fn step_held_unshared(&mut self, h_s: f64, mid: &TruthPoint, end: &TruthPoint) {
        self.cache.lineage = None;
        self.step_at(h_s, mid);
        self.s.last = *end;
    }

    /// Takes part in the process-wide memo: from now on [`Companion::propagate_held`] and
    /// [`Companion::reinitialise_at`] take a step another companion of the same starting
    /// state and history has computed, instead of computing it (same bits either way).
    pub fn shared(mut self) -> Self {
        self.cache.lineage = shared::root(self.s.bits());
        self
    }

    /// How many of its held steps and re-initialisations this companion computed itself,
    /// rather than took from the memo (since it was built or read back).
    pub fn steps_computed(&self) -> u64 {
        self.cache.computed
    }

    /// The true point the companion is at (the end of its last step).
    pub fn last_point(&self) -> TruthPoint {
        self.s.last
    }

    /// One exact step of `h_s` (s) with F held at `mid` (the step's middle), ending at the
    /// true point `end`. A `h_s` that is not finite and positive propagates nothing.
    pub fn propagate_held(&mut self, h_s: f64, mid: &TruthPoint, end: &TruthPoint) {
        if !(h_s > 0.0 && h_s.is_finite()) {
            return;
        }
        self.memoised(step_key(Op::Held, h_s, mid, end), |c| {
            c.step_at(h_s, mid);
            c.s.last = *end;
        });
    }

    /// Propagates `h_s` (s, ≥ 0) with F held at `here`, then resets the navigation states
    /// there ([`Companion::reset_navigation`]). Only the sensor states survive the reset and
    /// their dynamics do not involve the truth, so which F is held does not matter.
    pub fn reinitialise_at(&mut self, h_s: f64, here: &TruthPoint) {
        self.memoised(step_key(Op::Reinitialise, h_s, here, here), |c| {
            if h_s > 0.0 && h_s.is_finite() {
                c.step_at(h_s, here);
            }
            c.s.last = *here;
            c.set_navigation_initial();
        });
    }

    /// Runs `op`, or takes its result from the memo when this state is shared and another
    /// companion has run it.
    fn memoised(&mut self, key: shared::StepKey, op: impl FnOnce(&mut Self)) {
        if let Some(from) = self.cache.lineage
            && let Some((to, state)) = shared::lookup(from, &key)
        {
            // Same lineage, so the same layout: copy without allocating.
            self.s.p.copy_from(&state.p);
            self.s.mean.copy_from(&state.mean);
            self.s.time_s = state.time_s;
            self.s.last = state.last;
            self.cache.lineage = Some(to);
            return;
        }
        op(self);
        self.cache.computed += 1;
        self.cache.lineage = self
            .cache
            .lineage
            .and_then(|from| shared::insert(from, key, &self.s));
    }

    /// GNSS re-initialisation: navigation block back to its initial covariance (attitude
    /// mapped at the current true attitude), its mean to zero, cross terms with the sensor
    /// states cleared, sensor states kept — as [`crate::run::Run::reinitialise`] does.
    pub fn reset_navigation(&mut self) {
        self.cache.lineage = None;
        self.set_navigation_initial();
    }

    /// Time propagated since construction (s); re-initialisation does not reset it.
    pub fn time_s(&self) -> f64 {
        self.s.time_s
    }

    /// Mean and covariance of the navigation errors now.
    pub fn nav_moments(&self) -> NavMoments {
        NavMoments {
            time_s: self.s.time_s,
            mean: SVector::<f64, 9>::from_iterator(self.s.mean.iter().take(NAV_STATES).copied()),
            cov: SMatrix::<f64, 9, 9>::from_fn(|i, j| self.s.p[(i, j)]),
        }
    }
}
