"""Convergence of the span quadrature (flycas.aero) over one wing beat.

For n span points per wing, the total aerodynamic force and torque on the body (both wings, lift + drag + added
mass) are sampled at 200 instants of a wing beat, for (a) the tethered fly and (b) the fly moving at 0.5 m/s
forward and 0.3 m/s down with a pitch rate, and compared with a 200-point reference.  The error is
max_t |F_n(t) - F_200(t)| / max_t |F_200(t)| (likewise for the torque): relative to the force scale of the beat,
since a pointwise relative error is meaningless where the force passes through zero.

Run:  python benchmarks/quadrature_convergence.py
"""

from __future__ import annotations

import sys

import numpy as np

from flycas.model import FlyModel, ModelOptions, long_to_full
from flycas.params import FlyParams

NS = (4, 6, 8, 10, 12, 16, 20, 24, 32, 48, 64)
N_REF = 200
N_TIME = 200


def loads_over_beat(n_span: int, x: np.ndarray, params: FlyParams) -> tuple[np.ndarray, np.ndarray]:
    model = FlyModel.build(ModelOptions(n_span=n_span))
    ts = np.arange(N_TIME) * params.period / N_TIME
    f = model.body_loads_free.map(N_TIME)
    out = f(np.tile(x.reshape(-1, 1), (1, N_TIME)), ts.reshape(1, -1),
            np.tile(params.to_vector().reshape(-1, 1), (1, N_TIME)))
    names = model.body_loads_free.name_out()
    return np.asarray(out[names.index("F_aero")]), np.asarray(out[names.index("tau_aero")])


def cases():
    rest = np.asarray(long_to_full([0, 0, 0, 0, 0, 0.0])).ravel()
    moving = np.asarray(long_to_full([0, 0, 0.2, 0.5, -0.3, 0.02])).ravel()
    return {"tethered": rest, "moving": moving}


def study(params: FlyParams | None = None, ns=NS) -> dict[str, dict[int, tuple[float, float]]]:
    """{case: {n: (force error, torque error)}} relative to the 200-point reference."""
    params = FlyParams() if params is None else params
    out = {}
    for name, x in cases().items():
        F_ref, T_ref = loads_over_beat(N_REF, x, params)
        fs = np.max(np.linalg.norm(F_ref, axis=0))
        ts = np.max(np.linalg.norm(T_ref, axis=0))
        row = {}
        for n in ns:
            F, T = loads_over_beat(n, x, params)
            row[n] = (float(np.max(np.linalg.norm(F - F_ref, axis=0)) / fs),
                      float(np.max(np.linalg.norm(T - T_ref, axis=0)) / ts))
        out[name] = row
    return out


def main() -> int:
    res = study()
    print(f"span quadrature error vs {N_REF} points, max over a wing beat / max force (torque)")
    print(f"{'n':>4} " + " ".join(f"{c + ' F':>14} {c + ' tau':>14}" for c in res))
    for n in NS:
        print(f"{n:>4} " + " ".join(f"{res[c][n][0]:14.2e} {res[c][n][1]:14.2e}" for c in res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
