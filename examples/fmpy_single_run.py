"""One run of InsCoast.fmu in fmpy: the study's 20 s of free-inertial coasting.

    cargo xtask fmu
    python examples/fmpy_single_run.py [target/fmu/InsCoast.fmu] [--seed 1]

Prints the INS − truth errors at the end of the run, the covariance companion's predicted
horizontal RMS and whether the alert limits were exceeded.
"""

import argparse

from fmpy import simulate_fmu


def main():
    p = argparse.ArgumentParser(description="One 20 s run of InsCoast.fmu in fmpy")
    p.add_argument("fmu", nargs="?", default="target/fmu/InsCoast.fmu")
    p.add_argument("--seed", type=int, default=1, help="random seed of the run")
    p.add_argument("--stop-time", type=float, default=20.0, help="run length (s)")
    a = p.parse_args()

    result = simulate_fmu(
        a.fmu,
        fmi_type="CoSimulation",
        stop_time=a.stop_time,
        output_interval=0.01,
        start_values={"seed": a.seed},
    )
    end = result[-1]
    print(f"InsCoast, seed {a.seed}, t = {end['time']:.2f} s")
    print(f"  position error N/E/D: {end['pos_err_n_m']:+.3f} {end['pos_err_e_m']:+.3f} "
          f"{end['pos_err_d_m']:+.3f} m, horizontal {end['pos_err_h_m']:.3f} m")
    print(f"  velocity error N/E/D: {end['vel_err_n_mps']:+.4f} {end['vel_err_e_mps']:+.4f} "
          f"{end['vel_err_d_mps']:+.4f} m/s")
    print(f"  attitude error r/p/y: {end['att_err_roll_deg']:+.4f} {end['att_err_pitch_deg']:+.4f} "
          f"{end['att_err_yaw_deg']:+.4f} deg")
    print(f"  predicted horizontal RMS (covariance companion): {end['sigma_h_m']:.3f} m")
    print(f"  HAL exceeded: {bool(end['hal_exceeded'])}, VAL exceeded: {bool(end['val_exceeded'])}")


if __name__ == "__main__":
    main()
