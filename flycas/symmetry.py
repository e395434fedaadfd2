"""The fore-aft symmetry of the model fly and of its orbits.

The longitudinal model is equivariant under the reflection x -> -x of the lab and body frames (the body ellipsoid,
the hinges on the body axis, gravity and the air are mirror-symmetric) whenever the wing motion is: the wing axes
half a beat later are the mirror images of the present ones,

    s_hat(t + T/2) = M s_hat(t),   c_hat(t + T/2) = M c_hat(t),   M = diag(-1, 1, 1)

(the paper's kinematics with phi_0 = 0, psi_0 = 90 deg and no deviation have it).  A symmetric orbit is then its
own mirror image half a beat later: with s = (v_x, v_z, theta_b, omega_y),

    s(t + T/2) = R s(t),   R = diag(-1, 1, -1, -1),

so its mean forward speed is zero.  At a symmetry-breaking branch point (a real multiplier +1 of the full beat, -1
of the half-beat map) a pair of mirror-image asymmetric orbits branches off; a solve from rest near one may land on
either.  :func:`orbit_symmetry` measures both properties so that a report can say which orbit was found.
"""

from __future__ import annotations

import numpy as np

__all__ = ["orbit_symmetry", "model_symmetry_deviation", "SYMMETRY_TOL"]

SYMMETRY_TOL = 1e-6
"""An orbit (model) counts as symmetric when its scaled deviation from the mirror image is below this."""

_R = np.array([-1.0, 1.0, -1.0, -1.0])
_M = np.array([-1.0, 1.0, 1.0])


def model_symmetry_deviation(params, options, n: int = 64) -> float:
    """max over n phases of |s_hat(t + T/2) - M s_hat(t)| and |c_hat(t + T/2) - M c_hat(t)| (right wing)."""
    from .animation import wing_axes_function

    f = wing_axes_function(options)
    T = params.period
    p = params.to_vector()
    t = T * np.arange(n) / n
    fm = f.map(n)
    a = fm(t.reshape(1, -1), np.tile(p.reshape(-1, 1), (1, n)))
    b = fm((t + T / 2).reshape(1, -1), np.tile(p.reshape(-1, 1), (1, n)))
    dev = 0.0
    for k in (0, 1):  # s and c of the right wing
        A, B = np.asarray(a[k]), np.asarray(b[k])
        dev = max(dev, float(np.max(np.abs(B - _M[:, None] * A))))
    return dev


def _half_shift(t, S, T):
    """S(t + T/2) at the sample times t (rows of S; periodic)."""
    n = len(t)
    dt = np.diff(t)
    uniform = n >= 2 and np.ptp(dt) <= 1e-9 * T and abs(n * dt[0] - T) <= 1e-9 * T
    if uniform and n % 2 == 0:
        return np.roll(S, -n // 2, axis=0)
    from scipy.interpolate import CubicSpline

    tt = np.r_[t, t[0] + T]
    SS = np.vstack([S, S[:1]])
    return CubicSpline(tt, SS, bc_type="periodic", axis=0)((t + T / 2 - t[0]) % T + t[0])


def orbit_symmetry(orbit) -> dict:
    """{'model_symmetric', 'model_deviation', 'orbit_symmetric', 'deviation'} of a longitudinal PeriodicOrbit.

    deviation: max over the samples of |s_i(t + T/2) - R_i s_i(t)| / scale_i, the states scaled by their typical
    sizes (0.1 m/s, 0.1 m/s, 0.1 rad, 0.02 rad/ms); ``orbit_symmetric`` is None when the model itself has no
    fore-aft symmetry at these parameters (then the orbit cannot have it)."""
    from .phase import STATE_SCALE
    from .states import long_to_poincare

    mdev = model_symmetry_deviation(orbit.params, orbit.model_options)
    S = long_to_poincare(np.asarray(orbit.states, float))
    t = np.asarray(orbit.t, float)
    if not np.all(np.isfinite(S)) or len(t) < 4:
        return {"model_symmetric": bool(mdev <= SYMMETRY_TOL), "model_deviation": mdev, "orbit_symmetric": None,
                "deviation": float("nan")}
    shifted = _half_shift(t, S, orbit.period)
    dev = float(np.max(np.abs(shifted - _R * S) / np.asarray(STATE_SCALE)))
    msym = bool(mdev <= SYMMETRY_TOL)
    return {"model_symmetric": msym, "model_deviation": mdev,
            "orbit_symmetric": bool(dev <= SYMMETRY_TOL) if msym else None, "deviation": dev}

