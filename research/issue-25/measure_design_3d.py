"""Issue 25 item 2: the 3-D design model's sets and flights, beside the planar design, in one run.

Run from the repository root:

    PYTHONPATH=src MPLBACKEND=Agg python research/issue-25/measure_design_3d.py

Prints (README.md in this folder quotes the output):

1. the sets: planar (full, minimal lifting) and 3-D (minimal, full), each its wall time, t*,
   rows and lifted coordinates, default parameters, and with a 25 deg tilt limit;
2. governed and ungoverned flights of the 3-D design plant: the climbing helix and the dive;
3. the in-loop governor step, planar against 3-D, numpy and numba kernels, same run;
4. the envelope between the samples (20 points a sample), and what the torque model leaves out: along the governed flights, the torques the thrust axis
   really needs (its pitch and roll's second derivative, by central differences on a 0.5 ms
   grid) put in place of the paper's, and the rotor thrusts that gives.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from refgov.core.governors import PolynomialReferenceGovernor
from refgov.core.systems import zoh_discretise
from refgov.quadrotor.closed_loop import plant_closed_loop
from refgov.quadrotor.control import nominal_reference
from refgov.quadrotor.design import compute_envelope_design, design_envelope
from refgov.quadrotor.design_3d import (
    attitude_3d,
    design_state_3d,
    envelope_excess_3d,
    plant_closed_loop_3d,
    rotor_thrusts_3d,
    virtual_acceleration,
)
from refgov.quadrotor.design_3d_sets import compute_design_3d
from refgov.quadrotor.design_3d_flight import SpiralReference, fly_design_3d
from refgov.quadrotor.flat_output import FlatOutput
from refgov.quadrotor.model import design_state
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix
from refgov.quadrotor.trajectories import Circle

P = QuadrotorParameters()
FLIGHTS = {
    "helix (R 1.8 m, 1.5 rad/s, climbing 1 m/s)": (SpiralReference(1.8, 1.5, 1.0), 10.0),
    "dive (R 1.8 m, 1.2 rad/s, descending 3 m/s)": (SpiralReference(1.8, 1.2, -3.0), 8.0),
}


def sets() -> dict:
    print("## 1. Sets (wall time of the computation, no cache)")
    print(f"{'design':44s} {'set':5s} {'seconds':>8s} {'t*':>4s} {'rows':>6s} {'coords':>6s}")
    out = {}
    for label, params in (("default", P), ("tilt 25 deg", dataclasses.replace(P, tilt_max=math.radians(25)))):
        for lifting in ("full", "minimal"):
            start = time.perf_counter()
            d = compute_envelope_design(params, lifting)
            seconds = time.perf_counter() - start
            for s in (d.Z1, d.Z):
                print(f"{'planar ' + lifting + ', ' + label:44s} {s.name:5s} {seconds if s.name == 'Z' else s.seconds:8.2f} "
                      f"{s.t_star:4d} {s.H.shape[0]:6d} {s.basis.size:6d}")
        for floor in ("linear", "exact"):
            for lifting in ("minimal", "full"):
                start = time.perf_counter()
                d3 = compute_design_3d(params, lifting, floor=floor)
                seconds = time.perf_counter() - start
                out[(label, lifting, floor)] = d3
                for s in (d3.Z1, d3.Z):
                    print(f"{'3-D ' + lifting + ', ' + floor + ' floor, ' + label:44s} {s.name:5s} "
                          f"{seconds if s.name == 'Z' else s.seconds:8.2f} "
                          f"{s.t_star:4d} {s.H.shape[0]:6d} {s.basis.size:6d}")
    print("(Z's seconds: both sets, from the parameters; Z1's: O_inf,Z1 and its box alone)")
    return out


def flights(design, exact) -> dict:
    print("\n## 2. Flights of the 3-D design plant (default parameters, minimal lifting)")
    results = {}
    for name, (ref, duration) in FLIGHTS.items():
        for governed in (True, False):
            f = fly_design_3d(design, ref, duration, governed=governed, backend="numpy")
            results[(name, governed)] = f
            late = np.abs(f.altitude_error[f.t >= 3.0])
            print(f"{name:46s} {'governed  ' if governed else 'ungoverned'} violations {f.violations:4d}/{f.t.size}"
                  f"  max excess {f.excess.max():+.4f}  min kappa {f.kappa.min():.3f}"
                  f"  |z - z_c| max {np.abs(f.altitude_error).max():.3f} m (after 3 s {late.max():.3f} m)"
                  f"  inadmissible {f.inadmissible_steps}")
        g = fly_design_3d(exact, ref, duration, backend="numpy")
        print(f"{name:46s} governed, exact floor: violations {g.violations}, min kappa {g.kappa.min():.3f}, "
              f"samples with kappa < 1: {np.count_nonzero(g.kappa < 1.0)} (linear floor: "
              f"{np.count_nonzero(results[(name, True)].kappa < 1.0)})")
    return results


def climb_sweep(design) -> None:
    print("\n## 2b. The coupling: the 1.8 m circle at 1.0 rad/s with climb rates, ungoverned / governed")
    for climb in (-3.0, -2.0, 0.0, 2.0, 5.0, 6.5):
        ref = SpiralReference(1.8, 1.0, climb)
        f = fly_design_3d(design, ref, 8.0, governed=False, backend="numpy")
        z = design_state_3d(f.states, f.references)
        T = rotor_thrusts_3d(P, z)
        theta, phi = attitude_3d(P, z)
        g = fly_design_3d(design, ref, 8.0, backend="numpy")
        print(f"climb {climb:+4.1f} m/s  ungoverned: violations {f.violations:3d}/{f.t.size}, T in [{T.min():+.2f}, "
              f"{T.max():.2f}] N, max pitch {math.degrees(np.abs(theta).max()):5.1f} deg, max roll "
              f"{math.degrees(np.abs(phi).max()):5.1f} deg;  governed: violations {g.violations}, "
              f"|z - z_c| after 3 s {np.abs(g.altitude_error[g.t >= 3.0]).max():.3f} m")


def _planar_flight_steps(design, backend: str, duration: float = 10.0, track: list | None = None) -> np.ndarray:
    """The planar governor on the paper's circle (1.8 m, 1.5 rad/s) on the planar design plant
    (step times; with ``track``, the position errors and kappas are appended to it)."""
    F, G = plant_closed_loop(P)
    Ad, Bd = zoh_discretise(F, G, P.Ts)
    gov = PolynomialReferenceGovernor.from_set(design.Z, backend=backend)
    circle = Circle(radius=1.8, rate=1.5)
    n = int(round(duration / P.Ts))
    t = np.arange(n) * P.Ts
    flat = circle.flat(t)
    s = np.zeros(8)
    s[:2] = flat.pos[0]
    v = np.zeros(2)
    state_index = [0, 1, 2, 4, 5, 6]
    seconds = np.empty(n)
    for k in range(n):
        v_nom = nominal_reference(P, s, FlatOutput(*(a[k] for a in flat.as_array())))
        x = design_state(s, v)[state_index]
        start = time.perf_counter()
        v, kappa, _ = gov.step_trusted(x, v, v_nom)
        seconds[k] = time.perf_counter() - start
        if track is not None:
            track.append((float(np.linalg.norm(s[:2] - flat.pos[k])), kappa))
        s = Ad @ s + Bd @ v
    return seconds


def step_times(design3) -> None:
    print("\n## 3. In-loop governor step (step_trusted), same run, 10 s flights at 100 Hz")
    planar = design_envelope(P, "minimal", cache=False)
    planar_full = design_envelope(P, "full", cache=False)
    ref, _ = FLIGHTS["helix (R 1.8 m, 1.5 rad/s, climbing 1 m/s)"]
    for backend in ("numpy", "numba"):
        for label, seconds in (
            ("planar full (1479 rows), paper circle", _planar_flight_steps(planar_full, backend)),
            ("planar minimal, paper circle", _planar_flight_steps(planar, backend)),
            ("3-D minimal, helix", fly_design_3d(design3, ref, 10.0, backend=backend).step_seconds),
        ):
            us = seconds[1:] * 1e6  # the first step warms the kernel
            print(f"{backend:6s} {label:40s} median {np.median(us):7.1f} us  p99 {np.percentile(us, 99):7.1f} us"
                  f"  max {us.max():8.1f} us")


def torque_model(results) -> None:
    print("\n## 4. The torque model: the thrust axis's own angular acceleration in place of the paper's")
    F, G = plant_closed_loop_3d(P)
    sub = 20
    h = P.Ts / sub
    Ad, Bd = zoh_discretise(F, G, h)
    inverse = np.linalg.inv(mixing_matrix(P))
    for (name, governed), f in results.items():
        if not governed:
            continue
        # dense states: sub-steps of each sample with its reference held
        dense = [f.states[0]]
        refs = []
        for k in range(f.t.size - 1):
            s = f.states[k]
            for _ in range(sub):
                s = Ad @ s + Bd @ f.references[k]
                dense.append(s)
                refs.append(f.references[k])
        S = np.array(dense[:-1])
        V = np.array(refs)
        z = design_state_3d(S, V)
        theta, phi = attitude_3d(P, z)
        # central second differences (interior points); the model's torques: J times the chain's q', p'
        inner = slice(1, -1)
        theta_dd = (theta[2:] - 2 * theta[1:-1] + theta[:-2]) / h**2
        phi_dd = (phi[2:] - 2 * phi[1:-1] + phi[:-2]) / h**2
        rates = S @ F.T + V @ G.T
        model_tau = np.stack([P.J_xx * rates[inner, 7], P.J_yy * rates[inner, 4]], -1)
        true_tau = np.stack([P.J_xx * phi_dd, P.J_yy * theta_dd], -1)
        c = P.m * np.linalg.norm(virtual_acceleration(P, z[inner]), axis=-1)
        wrench = np.column_stack([c, true_tau, np.zeros(c.size)])
        T = wrench @ inverse.T
        excess = np.maximum(-T.min(axis=1), T.max(axis=1) - P.T_max)
        w = z[inner, 9]
        # samples only (every sub-th point), so the count compares with the flight's
        at_samples = excess[sub - 1::sub]
        between = envelope_excess_3d(P, z)  # the model's own envelope, 20 points a sample
        print(f"{name:46s} between samples (model torques): max excess {between.max():+.2e}")
        print(f"{name:46s} 1 + w in [{1 + w.min():.2f}, {1 + w.max():.2f}]"
              f"  |tau_true - tau_model| max {np.abs(true_tau - model_tau).max() * 1e3:.1f} mN m"
              f" (model max {np.abs(model_tau).max() * 1e3:.1f})"
              f"  samples outside [0, T_max] with tau_true: {int(np.count_nonzero(at_samples > 1e-9))}"
              f"/{at_samples.size}, worst {max(at_samples.max(), 0.0):.3f} N")


def level_flight(design3) -> None:
    print("\n## 6. A level flight: the paper's circle (1.8 m, 1.5 rad/s, 10 s), planar design against 3-D")
    planar = design_envelope(P, "full", cache=False)
    track: list = []
    _planar_flight_steps(planar, "numpy", track=track)
    err = np.array([e for e, _ in track])
    kap = np.array([k for _, k in track])
    f = fly_design_3d(design3, SpiralReference(1.8, 1.5, 0.0), 10.0, backend="numpy")
    err3 = np.linalg.norm(f.states[:, :2] - SpiralReference(1.8, 1.5, 0.0).flat(f.t).pos[:, :2], axis=1)
    for label, e, k, extra in (("planar full", err, kap, ""),
                               ("3-D minimal", err3, f.kappa, f", violations {f.violations}")):
        print(f"{label:12s} rms position error {np.sqrt(np.mean(e ** 2)):.3f} m, last 5 s {np.sqrt(np.mean(e[-500:] ** 2)):.4f} m,"
              f" samples with kappa < 1: {np.count_nonzero(k < 1.0)}{extra}")


def layout_x() -> None:
    print("\n## 5. The 'x' layout (every rotor carries roll and pitch): the sets and the two flights")
    params = dataclasses.replace(P, layout="x")
    start = time.perf_counter()
    d = compute_design_3d(params)
    seconds = time.perf_counter() - start
    print(f"3-D minimal, x layout: {seconds:.2f} s, Z1 t* {d.Z1.t_star} rows {d.Z1.H.shape[0]}, "
          f"Z t* {d.Z.t_star} rows {d.Z.H.shape[0]} coords {d.Z.basis.size}")
    for name, (ref, duration) in FLIGHTS.items():
        counts = [fly_design_3d(d, ref, duration, governed=g, backend="numpy").violations for g in (True, False)]
        print(f"{name:46s} violations governed {counts[0]}, ungoverned {counts[1]}")


def main() -> None:
    designs = sets()
    design3 = designs[("default", "minimal", "linear")]
    results = flights(design3, designs[("default", "minimal", "exact")])
    climb_sweep(design3)
    step_times(design3)
    torque_model(results)
    layout_x()
    level_flight(design3)


if __name__ == "__main__":
    main()
