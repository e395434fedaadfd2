"""Measured numbers of the model's acceptance checks (momentum drift, energy, symmetry, quaternion norm,
independent implementation, AD vs finite differences, RHS time), printed for the record.

Run:  python benchmarks/model_report.py
"""

from __future__ import annotations

import sys
import time

import casadi as ca
import numpy as np

from flycas.baselines import fly_numpy
from flycas.model import FlyModel, ModelOptions, long_to_full, rest_state
from flycas.params import FlyParams, param_index, symbolic_vector
from flycas.free_flight import simulate, tethered_force


def _rng_state(rng, sv=0.3, sw=0.05):
    x = np.zeros(13)
    x[0:3] = rng.normal(size=3)
    x[3:6] = sv * rng.normal(size=3)
    q = rng.normal(size=4)
    x[6:10] = q / np.linalg.norm(q)
    x[10:13] = sw * rng.normal(size=3)
    return x


def main() -> int:
    rng = np.random.default_rng(10)
    rigid = FlyModel.build(ModelOptions(aero=False))
    model = FlyModel.build(ModelOptions())
    prm0 = FlyParams().with_values(gravity_m_s2=0.0, deviation_amplitude_deg=10.0, stroke_mean_deg=5.0)
    res = simulate(prm0, beats=10, x0=_rng_state(rng, 0.2, 0.05), kind="3d", samples_per_beat=20, rtol=1e-13,
                   atol=1e-15, options=ModelOptions(aero=False), backend="vm")
    P = np.array([np.asarray(rigid.momenta(x, t, prm0.to_vector())[0]).ravel() for t, x in zip(res.t, res.states)])
    L = np.array([np.asarray(rigid.momenta(x, t, prm0.to_vector())[1]).ravel() for t, x in zip(res.t, res.states)])
    print(f"momentum drift over 10 beats (no gravity, no aero): linear "
          f"{np.max(np.linalg.norm(P - P[0], axis=1)) / np.linalg.norm(P[0]):.2e}, angular "
          f"{np.max(np.linalg.norm(L - L[0], axis=1)) / np.linalg.norm(L[0]):.2e}")
    x, t, p = ca.SX.sym("x", 13), ca.SX.sym("t"), ca.SX.sym("p", rigid.n_p)
    kin, pot = rigid.energy(x, t, p)
    dE = ca.Function("dE", [x, t, p], [ca.jtimes(kin + pot, x, rigid.rhs(x, t, p)) + ca.jacobian(kin + pot, t)])
    worst = 0.0
    for _ in range(30):
        xs, ts = _rng_state(rng), rng.uniform(0, 5)
        e, pw = float(dE(xs, ts, FlyParams().to_vector())), float(rigid.joint_power(xs, ts, FlyParams().to_vector()))
        worst = max(worst, abs(e - pw) / abs(pw))
    print(f"work-energy theorem, max relative error at 30 random states: {worst:.2e}")
    x0 = np.asarray(long_to_full([0.0, 0.0, 0.3, 0.2, -0.1, 0.02])).ravel()
    s = simulate(FlyParams(), beats=5, x0=x0, kind="3d", samples_per_beat=20)
    print(f"symmetric flapping, max lateral state over 5 beats: {np.max(np.abs(s.states[:, [1, 4, 7, 9, 10, 12]])):.1e}")
    q = simulate(FlyParams().with_values(deviation_amplitude_deg=8.0), beats=50, x0=_rng_state(rng, 0.1, 0.02),
                 kind="3d", samples_per_beat=4)
    print(f"quaternion norm error over 50 beats: {q.quaternion_norm_error:.1e}")
    worst = 0.0
    for _ in range(50):
        prm = FlyParams().with_values(hinge_height_mm=rng.uniform(-2, 8), stroke_amplitude_deg=rng.uniform(40, 100),
                                      wing_mass_mg=rng.uniform(1e-3, 2e-2), deviation_amplitude_deg=rng.uniform(0, 15))
        xs, ts = _rng_state(rng), rng.uniform(0, 5)
        a, b = (np.asarray(v).ravel() for v in rigid.accelerations(xs, ts, prm.to_vector()))
        ra, rb = fly_numpy.body_accelerations(xs, ts, prm.to_dict(), aero=False)
        worst = max(worst, np.linalg.norm(np.r_[a - ra, b - rb]) / np.linalg.norm(np.r_[ra, rb]))
    print(f"independent NumPy model, body accelerations, max relative difference at 50 samples: {worst:.1e}")
    pv, z = symbolic_vector(FlyParams(), ["hinge_height_mm"])
    J = ca.Function("J", [x, t, z], [ca.jacobian(model.rhs(x, t, pv), z)])
    xs = _rng_state(rng)
    i = param_index("hinge_height_mm")
    pp, pm = FlyParams().to_vector(), FlyParams().to_vector()
    pp[i] += 1e-6
    pm[i] -= 1e-6
    fd = (np.asarray(model.rhs(xs, 0.3, pp)) - np.asarray(model.rhs(xs, 0.3, pm))).ravel() / 2e-6
    ad = np.asarray(J(xs, 0.3, 1.0)).ravel()
    print(f"d rhs / d h: AD vs central difference, relative: {np.linalg.norm(ad - fd) / np.linalg.norm(ad):.1e}")
    xr = rest_state(0.1)
    pvv = FlyParams().to_vector()
    model.rhs(xr, 0.3, pvv)
    t0 = time.perf_counter()
    for _ in range(2000):
        model.rhs(xr, 0.3, pvv)
    print(f"one 3-D RHS evaluation (CasADi VM, from Python): {(time.perf_counter() - t0) / 2000 * 1e6:.1f} us "
          f"({model.rhs.n_instructions()} instructions)")
    print(f"tethered force / weight at 70 deg: {tethered_force().mean_force_over_weight}")
    f20 = simulate(FlyParams(), beats=20)
    print(f"free flight from rest, mean v_z per beat, last 3 of 20: {f20.mean_vz_per_beat[-3:]} m/s")
    t0 = time.perf_counter()
    for _ in range(5):
        simulate(FlyParams(), beats=1, backend="c")
    print(f"time to simulate one wing beat (CVODES, rtol 1e-10, compiled): {(time.perf_counter() - t0) / 5 * 1e3:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
