#!/usr/bin/env python3
"""A vectorised numpy Monte Carlo of the linearised free-inertial error model: the peer that
``inscoast reproduce`` is timed against (issue 5).

It runs the same campaign as ``inscoast reproduce --no-figures``: six scenarios (all study
sources; initial velocity alone; accelerometers = Gauss–Markov + white alone; initial attitude
alone; gyros = Gauss–Markov + white alone; initial position alone), 1000 runs each, 20 s at
100 Hz, stationary level truth at DLR Oberpfaffenhofen, the default parameters of the
variable table. It prints, per scenario, the horizontal error at 20 s (mean, max, min, p50,
p95), mean |D|, RMS D and max |D|, and the wall time of the whole campaign (best of
``--repeat``).

The model is the linearisation documented in ``crates/inscoast/src/covariance.rs``, for the
stationary truth (v = 0, body = NED, f_n = −g_ned):

    δṙ = δv
    δv̇ = (∂g/∂φ / (R_N+h)) δr_N − (∂g/∂h) δr_D − [2ω_ie×] δv − [f_n×] ε + δf
    ε̇  = (Ω (sin φ, 0, cos φ) / (R_N+h)) δr_N − J δv − [ω_ie×] ε + δω
    J δv = (δv_E/(R_E+h), −δv_N/(R_N+h), −tan φ δv_E/(R_E+h))   (∂ω_en/∂v)

with δf = accelerometer Gauss–Markov bias + white noise and δω = gyro Gauss–Markov bias +
white noise, both held over each IMU sample as the library's runs hold them. The error state
of a run is [δr (3), δv (3), ε (3), gyro GM bias (3), accel GM bias (3)], only the blocks a
scenario needs. Discretisation over one IMU period dt:

    nav⁺ = Φ nav + Γ (b + w),   Φ = e^(A dt),  Γ = ∫₀^dt e^(A s) ds B   (zero-order hold)
    b⁺   = e^(−dt/τ) b + q √(τ/2 · (1 − e^(−2dt/τ))) n                 (exact Gauss–Markov)

so each step is exact for the sample-and-hold IMU errors; Φ and Γ are computed once (Taylor
series with scaling and squaring, numpy only). w is the white sampling noise, σ per sample.

Vectorisation: the state of all runs of a scenario is one (states, runs) array; each of the
2000 steps is one BLAS matrix product Φ_full @ X into a preallocated buffer plus one in-place
add of that step's noise. The Gaussian numbers (numpy's default_rng, PCG64) are drawn in
bulk, ``--chunk`` steps at a time, and mapped onto the states by one batched matrix product
per chunk. With ``--threads`` > 1 the chunks are drawn by worker threads (numpy releases the
GIL while it fills an array or multiplies matrices) while the main thread steps: the
multithreaded generation the numpy documentation describes. Every chunk has its own
generator, seeded by SeedSequence(seed, spawn_key=(scenario, chunk)), so the numbers do not
depend on the thread count (they do depend on ``--chunk``). They are not the library's
numbers (ChaCha8 streams), so the statistics agree with the CLI's within sampling error, not
exactly. The random draws dominate the cost (12 normals per run and step for all sources).

Not modelled, by design of the linearisation: the nonlinear model's second-order vertical
error of tilt-type sources (½ g (ε_N² + ε_E²)); so mean |D| of initial attitude and gyros is
far below the CLI's (covariance.rs, "Limits of a first-order model").

Run (numpy only; the timing does not include the start-up of Python and numpy)::

    python examples/numpy_peer.py                 # the campaign, best of 3, all cores
    python examples/numpy_peer.py --threads 1     # single-threaded
    python examples/numpy_peer.py --crossings     # also track alert-limit crossings every sample
    python examples/numpy_peer.py --check         # also the exact covariance of this model

``--check`` prints the 1σ of this discrete model at 20 s per source (exact covariance
propagation, outside the timing), to compare with ``inscoast covariance --interval-s 20``.
"""

import argparse
import math
import os
import sys
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor

import numpy as np

# --- WGS-84 and gravity (crates/inscoast/src/earth.rs) ------------------------------------
A_M = 6_378_137.0
FLAT = 1.0 / 298.257_223_563
B_M = A_M * (1.0 - FLAT)
E2 = FLAT * (2.0 - FLAT)
OMEGA_IE_RPS = 7.292_115e-5
GM_M3PS2 = 3.986_004_418e14
GAMMA_E_MPS2 = 9.780_325_335_9
SOMIGLIANA_K = 0.001_931_852_652_41
M_RATIO = OMEGA_IE_RPS**2 * A_M**2 * B_M / GM_M3PS2
G0_MPS2 = 9.806_65  # the unit of the "g" in accelerometer parameters

# --- Default parameters of the variable table (model_description/src/table.rs; also printed
# by `inscoast params`). Noise conventions as in crates/inscoast/src/config.rs with
# gm_convention = 0 (drive = density per √s) and white_convention = 0 (σ per sample). -------
PARAMS = {
    "seed": 1,
    "imu_rate_hz": 100.0,
    "latitude_deg": 48.081_333_333_333_33,
    "height_m": 1000.0,
    "init_pos_sigma_m": 0.5,
    "init_vel_sigma_h_mps": 0.004,
    "init_vel_sigma_v_mps": 0.01,
    "init_roll_sigma_deg": 0.1,
    "init_pitch_sigma_deg": 0.15,
    "init_yaw_sigma_deg": 0.15,
    "gyro_gm_tau_s": 5.5,
    "gyro_gm_drive_dps": 0.05,  # °/s/√s
    "gyro_white_dps": 0.05,  # °/s per sample
    "accel_gm_tau_s": 0.397,
    "accel_gm_drive_g": 0.001,  # g/√s
    "accel_white_g": 0.001,  # g per sample
}
DURATION_S = 20.0
RUNS = 1000
HORIZONTAL_LIMITS_M = (15.3, 17.3, 40.0)
VERTICAL_LIMITS_M = (5.3, 10.0)

# Sources, as named by the library (crates/inscoast/src/source.rs).
INIT_POS, INIT_VEL, INIT_ATT = "init_position", "init_velocity", "init_attitude"
GYRO_GM, GYRO_WHITE = "gyro_gauss_markov", "gyro_white"
ACCEL_GM, ACCEL_WHITE = "accel_gauss_markov", "accel_white"
ALL_SOURCES = (INIT_POS, INIT_VEL, INIT_ATT, GYRO_GM, GYRO_WHITE, ACCEL_GM, ACCEL_WHITE)

# The study's six scenarios, in the order of `inscoast reproduce` (campaign.rs Scenario::study).
SCENARIOS = (
    ("all sources", ALL_SOURCES),
    ("initial velocity", (INIT_VEL,)),
    ("accelerometers", (ACCEL_GM, ACCEL_WHITE)),
    ("initial attitude", (INIT_ATT,)),
    ("gyros", (GYRO_GM, GYRO_WHITE)),
    ("initial position", (INIT_POS,)),
)

# Full state layout: δr 0-2, δv 3-5, ε 6-8, gyro GM bias 9-11, accel GM bias 12-14.
R, V, E, BG, BA = 0, 3, 6, 9, 12


def local(lat_rad, h_m):
    """Radii R_N, R_E (m, without h) and normal gravity in NED (m/s²), as earth.rs Local."""
    s, c = math.sin(lat_rad), math.cos(lat_rad)
    s2 = s * s
    inv_w = 1.0 / math.sqrt(1.0 - E2 * s2)
    r_e = A_M * inv_w
    r_n = A_M * (1.0 - E2) * inv_w**3
    g0 = GAMMA_E_MPS2 * (1.0 + SOMIGLIANA_K * s2) * inv_w
    down = g0 * (
        1.0 - 2.0 / A_M * (1.0 + FLAT + M_RATIO - 2.0 * FLAT * s2) * h_m + 3.0 * h_m**2 / A_M**2
    )
    north = -8.08e-9 * h_m * 2.0 * s * c
    return r_n, r_e, np.array([north, 0.0, down])


def skew(v):
    """[v×]."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def expm(m):
    """Matrix exponential by scaling and squaring of a Taylor series (numpy only)."""
    norm = np.abs(m).sum(axis=1).max()
    s = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    a = m / 2.0**s
    term = np.eye(len(m))
    out = term.copy()
    for k in range(1, 30):
        term = term @ a / k
        out += term
        if np.abs(term).max() < 1e-18 * np.abs(out).max():
            break
    for _ in range(s):
        out = out @ out
    return out


def build_model(p):
    """Φ (15×15) and the noise map of the full error state, in SI units."""
    dt = 1.0 / p["imu_rate_hz"]
    lat, h = math.radians(p["latitude_deg"]), p["height_m"]
    sl, cl = math.sin(lat), math.cos(lat)
    r_n, r_e, g = local(lat, h)
    rn, re = r_n + h, r_e + h
    w_ie = OMEGA_IE_RPS * np.array([cl, 0.0, -sl])
    f_n = -g  # stationary level truth: the accelerometers measure −g
    # Gravity gradient by central differences, the steps covariance.rs uses.
    d_lat, d_h = 1e-4, 100.0
    dg_dlat = (local(lat + d_lat, h)[2] - local(lat - d_lat, h)[2]) / (2.0 * d_lat)
    dg_dh = (local(lat, h + d_h)[2] - local(lat, h - d_h)[2]) / (2.0 * d_h)
    jv = np.array([[0.0, 1.0 / re, 0.0], [-1.0 / rn, 0.0, 0.0], [0.0, -sl / cl / re, 0.0]])

    # Continuous nav dynamics A (9×9) and input map B (9×6: accel xyz, gyro xyz).
    a = np.zeros((9, 9))
    a[R : R + 3, V : V + 3] = np.eye(3)
    a[V : V + 3, R] = dg_dlat / rn
    a[V : V + 3, R + 2] = -dg_dh
    a[V : V + 3, V : V + 3] = -skew(2.0 * w_ie)
    a[V : V + 3, E : E + 3] = -skew(f_n)
    a[E : E + 3, R] = OMEGA_IE_RPS * np.array([sl, 0.0, cl]) / rn
    a[E : E + 3, V : V + 3] = -jv
    a[E : E + 3, E : E + 3] = -skew(w_ie)
    b = np.zeros((9, 6))
    b[V : V + 3, 0:3] = np.eye(3)  # C_b^n = I
    b[E : E + 3, 3:6] = np.eye(3)
    # Zero-order hold: expm([[A, B], [0, 0]] dt) = [[Φ, Γ], [0, I]].
    aug = np.zeros((15, 15))
    aug[:9, :9], aug[:9, 9:] = a, b
    ex = expm(aug * dt)
    phi_nn, gam = ex[:9, :9], ex[:9, 9:]

    def gm(tau_s, q):
        return math.exp(-dt / tau_s), q * math.sqrt(-0.5 * tau_s * math.expm1(-2.0 * dt / tau_s))

    dps = math.radians(1.0)
    g_phi, g_step = gm(p["gyro_gm_tau_s"], p["gyro_gm_drive_dps"] * dps)
    a_phi, a_step = gm(p["accel_gm_tau_s"], p["accel_gm_drive_g"] * G0_MPS2)
    g_white = p["gyro_white_dps"] * dps
    a_white = p["accel_white_g"] * G0_MPS2

    phi = np.zeros((15, 15))
    phi[:9, :9] = phi_nn
    phi[:9, BG : BG + 3] = gam[:, 3:6]
    phi[:9, BA : BA + 3] = gam[:, 0:3]
    phi[BG : BG + 3, BG : BG + 3] = g_phi * np.eye(3)
    phi[BA : BA + 3, BA : BA + 3] = a_phi * np.eye(3)
    # Noise channels (3 each): full-state column map, scaled to unit normals.
    noise = {
        ACCEL_WHITE: np.vstack([a_white * gam[:, 0:3], np.zeros((6, 3))]),
        GYRO_WHITE: np.vstack([g_white * gam[:, 3:6], np.zeros((6, 3))]),
        GYRO_GM: np.vstack([np.zeros((9, 3)), g_step * np.eye(3), np.zeros((3, 3))]),
        ACCEL_GM: np.vstack([np.zeros((12, 3)), a_step * np.eye(3)]),
    }
    init = {
        INIT_POS: (R, np.full(3, p["init_pos_sigma_m"])),
        INIT_VEL: (V, np.array([p["init_vel_sigma_h_mps"]] * 2 + [p["init_vel_sigma_v_mps"]])),
        # ε = (roll, pitch, yaw) errors at the level, north-aligned truth.
        INIT_ATT: (
            E,
            np.radians(
                [p["init_roll_sigma_deg"], p["init_pitch_sigma_deg"], p["init_yaw_sigma_deg"]]
            ),
        ),
    }
    steps = round(DURATION_S / dt)
    return {"dt": dt, "steps": steps, "phi": phi, "noise": noise, "init": init}


class Scenario:
    """One scenario reduced to the states and noise channels it needs."""

    def __init__(self, index, label, sources, model):
        self.index, self.label, self.sources = index, label, sources
        states = list(range(9))
        if GYRO_GM in sources:
            states += range(BG, BG + 3)
        if ACCEL_GM in sources:
            states += range(BA, BA + 3)
        self.n = len(states)
        self.phi = np.ascontiguousarray(model["phi"][np.ix_(states, states)])
        chans = [model["noise"][s][states] for s in (ACCEL_WHITE, GYRO_WHITE, GYRO_GM, ACCEL_GM)
                 if s in sources]
        # (states × channels): noise of one step = G @ z, z standard normal.
        self.g = np.ascontiguousarray(np.hstack(chans)) if chans else None
        self.m = 0 if self.g is None else self.g.shape[1]
        self.init = [(off, sig) for s, (off, sig) in model["init"].items() if s in sources]


def draw_chunk(seed, sc, chunk, k_steps, runs):
    """Noise of `k_steps` steps: a (k_steps, n, runs) array, one contiguous slab per step."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(sc.index, 1 + chunk)))
    z = rng.standard_normal((k_steps, sc.m, runs))
    return np.matmul(sc.g, z)


def initial_state(seed, sc, runs):
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(sc.index, 0)))
    x = np.zeros((sc.n, runs))
    for off, sig in sc.init:
        x[off : off + 3] = sig[:, None] * rng.standard_normal((3, runs))
    return x


class Crossings:
    """First sample at which any run exceeds each limit, and how many runs ever do."""

    def __init__(self, runs):
        self.h2 = np.empty(runs)
        self.tmp = np.empty(runs)
        self.h2max = np.zeros(runs)
        self.dmax = np.zeros(runs)
        self.first_h = {lim: None for lim in HORIZONTAL_LIMITS_M}
        self.next_h2 = min(HORIZONTAL_LIMITS_M) ** 2
        self.first_v = {lim: None for lim in VERTICAL_LIMITS_M}
        self.next_v = min(VERTICAL_LIMITS_M)

    def observe(self, x, k):
        h2, tmp = self.h2, self.tmp
        np.multiply(x[0], x[0], out=h2)
        np.multiply(x[1], x[1], out=tmp)
        h2 += tmp
        np.maximum(self.h2max, h2, out=self.h2max)
        np.abs(x[2], out=tmp)
        np.maximum(self.dmax, tmp, out=self.dmax)
        if h2.max() > self.next_h2:
            self._record(self.first_h, h2, k, square=True)
            rest = [lim for lim, v in self.first_h.items() if v is None]
            self.next_h2 = min(rest) ** 2 if rest else math.inf
        if tmp.max() > self.next_v:
            self._record(self.first_v, tmp, k, square=False)
            rest = [lim for lim, v in self.first_v.items() if v is None]
            self.next_v = min(rest) if rest else math.inf

    @staticmethod
    def _record(first, values, k, square):
        for lim in first:
            if first[lim] is None:
                over = np.flatnonzero(values > (lim * lim if square else lim))
                if over.size:
                    first[lim] = (k, int(over[0]))  # ties go to the lower run index


def run_campaign(model, runs, seed, threads, chunk, crossings):
    """All six scenarios; returns per-scenario final states (and crossings)."""
    steps = model["steps"]
    scenarios = [Scenario(i, lab, src, model) for i, (lab, src) in enumerate(SCENARIOS)]
    tasks = [(sc, c, min(chunk, steps - c * chunk))
             for sc in scenarios if sc.m for c in range((steps + chunk - 1) // chunk)]
    pool = ThreadPoolExecutor(threads) if threads > 1 else None
    ahead = 2 * threads
    pending = deque()
    next_task = 0

    def fill():
        nonlocal next_task
        while pool is not None and next_task < len(tasks) and len(pending) < ahead:
            sc, c, k = tasks[next_task]
            pending.append(pool.submit(draw_chunk, seed, sc, c, k, runs))
            next_task += 1

    def get_chunk(sc, c, k):
        if pool is None:
            return draw_chunk(seed, sc, c, k, runs)
        fill()
        w = pending.popleft().result()
        fill()
        return w

    fill()
    out = []
    try:
        for sc in scenarios:
            x = initial_state(seed, sc, runs)
            y = np.empty_like(x)
            phi = sc.phi
            cross = Crossings(runs) if crossings else None
            k = 0
            for c in range((steps + chunk - 1) // chunk):
                kk = min(chunk, steps - c * chunk)
                w = get_chunk(sc, c, kk) if sc.m else None
                for j in range(kk):
                    np.matmul(phi, x, out=y)
                    if w is not None:
                        y += w[j]
                    x, y = y, x
                    k += 1
                    if cross is not None:
                        cross.observe(x, k)
            out.append((sc, x[:3].copy(), cross))
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return out


def summarise(results, dt, crossings):
    print("Horizontal error at 20 s (m), and vertical error |D| at 20 s (m)")
    head = (f"{'scenario':18} {'mean':>8} {'max':>8} {'min':>8} {'p50':>8} {'p95':>8}"
            f" {'mean|D|':>8} {'rms D':>8} {'max|D|':>8}")
    print(head)
    means = {}
    for sc, ned, _ in results:
        hor = np.hypot(ned[0], ned[1])
        d = ned[2]
        p50, p95 = np.percentile(hor, [50, 95])
        means[sc.label] = (hor.mean(), hor.std(ddof=1) / math.sqrt(hor.size), np.abs(d).mean())
        print(f"{sc.label:18} {hor.mean():8.3f} {hor.max():8.3f} {hor.min():8.3f} {p50:8.3f}"
              f" {p95:8.3f} {np.abs(d).mean():8.3f} {math.sqrt(np.mean(d * d)):8.3f}"
              f" {np.abs(d).max():8.3f}")
    if crossings:
        print("\nFirst crossing of each alert limit over all runs (checked every sample)")
        for sc, _, cr in results:
            cells = []
            for lim, v in cr.first_h.items():
                cells.append(f"h>{lim:g}: " + (f"{v[0] * dt:.2f} s (run {v[1]})" if v else "never"))
            for lim in VERTICAL_LIMITS_M:
                cells.append(f"runs |D|>{lim:g}: {int((cr.dmax > lim).sum())}")
            print(f"{sc.label:18} " + "; ".join(cells))
    return means


def check_covariance(model):
    """1σ per axis at 20 s of this discrete model, per source, by exact covariance propagation."""
    phi = model["phi"]
    print("\n--check: 1σ of the position error at 20 s of this discrete model (m), per source")
    print(f"{'source':20} {'σN':>8} {'σE':>8} {'σD':>8} {'h rms':>8}")
    for s in ALL_SOURCES:
        p = np.zeros((15, 15))
        q = np.zeros((15, 15))
        if s in model["init"]:
            off, sig = model["init"][s]
            p[off : off + 3, off : off + 3] = np.diag(sig**2)
        else:
            q = model["noise"][s] @ model["noise"][s].T
        for _ in range(model["steps"]):
            p = phi @ p @ phi.T + q
        sd = np.sqrt(np.diag(p)[:3])
        print(f"{s:20} {sd[0]:8.4f} {sd[1]:8.4f} {sd[2]:8.4f} {math.hypot(sd[0], sd[1]):8.4f}")


# Means printed by `inscoast reproduce --no-figures --runs 1000` (seed 1, default table).
CLI_MEANS_M = {
    "all sources": 14.302,
    "initial velocity": 0.099,
    "accelerometers": 0.250,
    "initial attitude": 5.423,
    "gyros": 13.105,
    "initial position": 0.624,
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=RUNS, help="runs per scenario (default 1000)")
    ap.add_argument("--seed", type=int, default=PARAMS["seed"])
    ap.add_argument("--repeat", type=int, default=3, help="timed repetitions; best is reported")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                    help="threads drawing the noise (default: all cores; 1 = no worker threads)")
    ap.add_argument("--chunk", type=int, default=50, help="steps of noise drawn at a time")
    ap.add_argument("--crossings", action="store_true",
                    help="also track alert-limit crossings at every sample (extra work)")
    ap.add_argument("--check", action="store_true",
                    help="also print this model's exact 1σ at 20 s per source")
    args = ap.parse_args()
    for name, v in (("runs", args.runs), ("repeat", args.repeat), ("threads", args.threads),
                    ("chunk", args.chunk)):
        if v < 1:
            sys.exit(f"--{name} = {v}: must be at least 1")

    blas_env = {k: os.environ[k] for k in sorted(os.environ)
                if k.startswith(("OPENBLAS", "OMP_", "MKL_", "GOTO"))}
    print(f"numpy {np.__version__}, Python {sys.version.split()[0]}; "
          f"BLAS/OpenMP thread env vars: {blas_env if blas_env else 'none set'}")
    model = build_model(PARAMS)
    print(f"numpy peer: 6 scenarios × {args.runs} runs × {DURATION_S:g} s "
          f"({model['steps']} steps of {model['dt']} s), linearised model, seed {args.seed}, "
          f"{args.threads} thread(s), noise chunk {args.chunk} steps"
          + (", crossings every sample" if args.crossings else ""))

    times = []
    results = None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        results = run_campaign(model, args.runs, args.seed, args.threads, args.chunk,
                               args.crossings)
        times.append(time.perf_counter() - t0)
    print(f"wall time, all six scenarios: best {min(times):.3f} s of "
          f"{', '.join(f'{t:.3f}' for t in times)} s\n")
    means = summarise(results, model["dt"], args.crossings)

    print("\nMean horizontal error at 20 s vs `inscoast reproduce` (nonlinear model, other random"
          " numbers). SE of the difference = √2 × this mean's standard error (two independent"
          " samples of the same size)")
    print(f"{'scenario':18} {'numpy':>8} {'CLI':>8} {'diff':>8} {'diff %':>8} {'diff/SE':>8}")
    for label, (m, se, _) in means.items():
        c = CLI_MEANS_M[label]
        print(f"{label:18} {m:8.3f} {c:8.3f} {m - c:+8.3f} {100 * (m - c) / c:+8.1f}"
              f" {(m - c) / (math.sqrt(2.0) * se):+8.2f}")
    if args.check:
        check_covariance(model)


if __name__ == "__main__":
    main()
