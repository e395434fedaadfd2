"""Branch switching at a Hopf point: the first cycle from the normal form, then the branch of cycles.

At a Hopf point (x_H, lambda_H, omega, q, c1; :class:`~flycas.periodic.hopf.HopfPoint`) the cycles near it are,
to second order in their amplitude z (Kuznetsov, *Elements of Applied Bifurcation Theory*, sec. 3.5 and 5.4;
the centre-manifold terms h20, h11 of :mod:`flycas.periodic.hopf`)::

    x(t) = x*(lambda) + 2 Re(z e^{i w t} q) + Re(h20 z^2 e^{2 i w t}) + h11 |z|^2 + O(|z|^3),
    |z|^2 = -alpha' (lambda - lambda_H) / Re c1,      w = omega + omega' (lambda - lambda_H) + Im c1 |z|^2,

with x*(lambda) the equilibrium there and alpha' + i omega' the critical eigenvalue's derivative.  The amplitude
is chosen by the caller -- ``amplitude``, the cycle's RMS deviation from the equilibrium in the ODE's scaled states
(``ode.state_scale``), so |z| = amplitude / (sqrt 2 |q / s|) -- and the normal form gives the parameter,
lambda_1 = lambda_H - Re c1 |z|^2 / alpha', on the side where the cycles exist (lambda_1 < lambda_H for a
subcritical point with alpha' > 0).  :func:`cycle_from_hopf` solves the periodic orbit at lambda_1 from that guess
with period 2 pi / w (:func:`~flycas.periodic.solve_periodic`, Newton), and accepts it only if it did not collapse
onto the equilibrium (its amplitude within a factor :data:`COLLAPSE_FACTOR` of the requested one); on a failure it
retries with half the amplitude, twice.  :func:`cycles_from_hopf` continues that cycle away from the Hopf point with
:func:`flycas.periodic.continuation` (the orbit continuation as it is).  A degenerate Hopf point (l1 = 0) or one
without transversality (alpha' = 0) has no normal-form amplitude and is refused with a reason.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import FlycasError
from .collocation import Collocation
from .orbit_continuation import Branch, ContinuationOptions, continuation
from .equilibrium import solve_equilibrium
from .hopf import HopfPoint
from .ode import PeriodicODE
from .solve import PeriodicSolution, solve_periodic
from .solvers import Newton

__all__ = ["hopf_cycle_guess", "cycle_from_hopf", "cycles_from_hopf", "DEFAULT_AMPLITUDE", "COLLAPSE_FACTOR"]

DEFAULT_AMPLITUDE = 0.02
"""The first cycle's RMS deviation from the equilibrium, in scaled states: small enough for the second-order normal
form to be a guess inside Newton's basin, large enough to keep the solve away from the equilibrium."""

COLLAPSE_FACTOR = 4.0
"""A first cycle whose amplitude differs from the requested one by more than this factor is rejected (it collapsed
onto the equilibrium, or jumped to another cycle)."""


def _check_hopf(ode: PeriodicODE, hopf) -> None:
    if not isinstance(ode, PeriodicODE) or not ode.autonomous_kind:
        raise FlycasError("ode: expected an autonomous PeriodicODE")
    if not isinstance(hopf, HopfPoint):
        raise FlycasError(f"hopf: expected a HopfPoint (from locate_hopf or branch.hopf_points), got "
                          f"{type(hopf).__name__}")
    if hopf.ode_digest != ode.digest:
        raise FlycasError("hopf: a Hopf point of a different ODE")
    if not hopf.success:
        raise FlycasError(f"hopf: not a located Hopf point ({hopf.message})")
    if hopf.criticality == "degenerate" or not math.isfinite(hopf.l1) or hopf.c1.real == 0:
        raise FlycasError(f"hopf: a degenerate Hopf point (l1 = {hopf.l1:.3g}): the normal form gives no amplitude")
    if not math.isfinite(hopf.alpha_prime) or hopf.alpha_prime == 0:
        raise FlycasError(f"hopf: no transversality (d Re mu / d {hopf.parameter} = {hopf.alpha_prime:.3g}): the "
                          "eigenvalues do not cross the imaginary axis")


def _check_amplitude(amplitude) -> float:
    if isinstance(amplitude, bool) or not isinstance(amplitude, (int, float)) or not 0 < amplitude <= 1 \
            or amplitude != amplitude:
        raise FlycasError(f"amplitude = {amplitude!r}: expected a number in (0, 1] (RMS in scaled states)")
    return float(amplitude)


def side(hopf: HopfPoint) -> int:
    """+1 / -1: the side of lambda_H on which the cycles exist (sign of -Re c1 / alpha')."""
    return 1 if -hopf.c1.real / hopf.alpha_prime > 0 else -1


def hopf_cycle_guess(ode: PeriodicODE, hopf: HopfPoint, amplitude: float = DEFAULT_AMPLITUDE,
                     samples: int = 64) -> dict:
    """The normal form's cycle of the given ``amplitude`` near a Hopf point (module docstring).

    Returns {'params' (all parameters, the continued one at lambda_1), 'value' (lambda_1), 'samples' ((K, ns) the
    cycle at uniform phase), 'period', 'z' (|z|), 'equilibrium' (the Equilibrium at lambda_1)}."""
    _check_hopf(ode, hopf)
    amplitude = _check_amplitude(amplitude)
    s = ode.state_scale
    z = amplitude / (math.sqrt(2.0) * float(np.linalg.norm(hopf.q / s)))
    dlam = -hopf.c1.real * z * z / hopf.alpha_prime
    p = hopf.param_vector.copy()
    ip = ode.param_names.index(hopf.parameter)
    p[ip] = hopf.value + dlam
    fm_x_lam = _equilibrium_shift(ode, hopf, ip)
    eq = solve_equilibrium(ode, p, hopf.x + fm_x_lam * dlam)
    xe = eq.x if eq.success else hopf.x + fm_x_lam * dlam
    w = hopf.omega + hopf.omega_prime * dlam + hopf.c1.imag * z * z
    th = 2 * np.pi * np.arange(samples) / samples
    e1 = np.exp(1j * th)
    X = (xe[None, :] + 2 * np.real(z * e1[:, None] * hopf.q[None, :])
         + np.real(z * z * e1[:, None] ** 2 * hopf.h20[None, :]) + z * z * np.real(hopf.h11)[None, :])
    return {"params": ode.param_dict(p), "value": float(p[ip]), "samples": X, "period": 2 * math.pi / w,
            "z": z, "equilibrium": eq}


def _equilibrium_shift(ode: PeriodicODE, hopf: HopfPoint, ip: int) -> np.ndarray:
    from .equilibrium_forms import forms

    fm = forms(ode)
    p = hopf.param_vector
    return -np.linalg.solve(fm.jacobian(hopf.x, p), fm.param_jacobian(hopf.x, p)[:, ip])


def _amplitude(sol: PeriodicSolution, x_eq) -> float:
    X = sol.sample(64)
    return float(np.sqrt(np.mean(np.sum(((X - np.asarray(x_eq)[None, :]) / sol.ode.state_scale) ** 2, axis=1))))


def cycle_from_hopf(ode: PeriodicODE, hopf: HopfPoint, amplitude: float = DEFAULT_AMPLITUDE, *, transcription=None,
                    solver=None, backend: str | None = None, retries: int = 2) -> PeriodicSolution:
    """The first periodic orbit of the branch born at ``hopf``, solved from the normal form (module docstring).

    Parameters
    ----------
    ode : the autonomous PeriodicODE of the Hopf point
    hopf : a located HopfPoint of ``ode`` (:func:`~flycas.periodic.locate_hopf`, ``branch.hopf_points``)
    amplitude : the cycle's RMS deviation from the equilibrium in scaled states
    transcription : default Collocation(40, 4);  solver : default Newton();  backend : as for solve_periodic
    retries : halve the amplitude and retry this many times after a failed or collapsed solve

    Returns
    -------
    PeriodicSolution (``success=False`` with status 'collapsed' or the solver's status and a message when no
    attempt gives a cycle)
    """
    _check_hopf(ode, hopf)
    amplitude = _check_amplitude(amplitude)
    if isinstance(retries, bool) or not isinstance(retries, int) or not 0 <= retries <= 10:
        raise FlycasError(f"retries = {retries!r}: expected an integer in [0, 10]")
    tr = Collocation(40, 4) if transcription is None else transcription
    sv = Newton() if solver is None else solver
    notes = []
    sol = None
    for attempt in range(retries + 1):
        amp = amplitude / 2 ** attempt
        g = hopf_cycle_guess(ode, hopf, amp)
        sol = solve_periodic(ode, g["params"], guess=g["samples"], period=g["period"], transcription=tr, solver=sv,
                             backend=backend)
        if not sol.success:
            notes.append(f"amplitude {amp:.3g}: {sol.message}")
            continue
        got = _amplitude(sol, g["equilibrium"].x if g["equilibrium"].success else hopf.x)
        if not amp / COLLAPSE_FACTOR <= got <= amp * COLLAPSE_FACTOR:
            notes.append(f"amplitude {amp:.3g}: the solve converged to an orbit of amplitude {got:.3g} (collapsed "
                         "onto the equilibrium or another orbit)")
            sol.success, sol.status = False, "collapsed"
            continue
        sol.message = (f"{sol.message}; the cycle born at the Hopf point {hopf.parameter} = {hopf.value:.12g} "
                       f"({hopf.criticality}), amplitude {got:.3g} (normal form {amp:.3g}) at {hopf.parameter} = "
                       f"{g['value']:.12g}")
        return sol
    sol.message = "no cycle from the Hopf point's normal form: " + "; ".join(notes)
    return sol


def cycles_from_hopf(ode: PeriodicODE, hopf: HopfPoint, stop: float | None = None, max_steps: int = 100, *,
                     amplitude: float = DEFAULT_AMPLITUDE, transcription=None, solver=None,
                     backend: str | None = None, bounds: tuple[float, float] | None = None,
                     options: ContinuationOptions | None = None, user_values=None, callback=None) -> Branch:
    """The branch of periodic orbits born at a Hopf point: :func:`cycle_from_hopf`, then
    :func:`flycas.periodic.continuation` away from the Hopf point (module docstring).

    Parameters
    ----------
    ode, hopf, amplitude, transcription, solver, backend : as for :func:`cycle_from_hopf`
    stop : where the branch ends (on the side of the Hopf point where the cycles exist; checked)
    max_steps, bounds, options, user_values, callback : as for :func:`~flycas.periodic.continuation`

    Returns
    -------
    Branch of PeriodicSolutions (its first point the normal-form cycle); ``success=False`` with status 'failed'
    and no points when the first cycle cannot be solved

    Examples
    --------
    >>> from flycas.periodic import continue_equilibria, cycles_from_hopf, solve_equilibrium
    >>> from flycas.periodic.examples import brusselator
    >>> ode = brusselator()
    >>> eq = solve_equilibrium(ode, {"a": 1.0, "b": 1.5}, guess=[1.0, 1.5])
    >>> branch = continue_equilibria(ode, eq, "b", stop=3.0)
    >>> cycles = cycles_from_hopf(ode, branch.hopf_points[0], stop=2.5)
    >>> cycles.success, round(float(cycles.points[-1].params["b"]), 10)
    (True, 2.5)
    """
    _check_hopf(ode, hopf)
    sgn = side(hopf)
    if stop is not None:
        try:
            stop = float(stop)
        except (TypeError, ValueError):
            raise FlycasError(f"stop = {stop!r}: expected a number (a value of {hopf.parameter})") from None
        if (stop - hopf.value) * sgn <= 0:
            where = "above" if sgn > 0 else "below"
            raise FlycasError(f"stop = {stop:g}: the cycles born at this {hopf.criticality} Hopf point exist "
                              f"{where} {hopf.parameter} = {hopf.value:.10g} (l1 = {hopf.l1:.3g}, "
                              f"d Re mu / d {hopf.parameter} = {hopf.alpha_prime:.3g})")
    sol = cycle_from_hopf(ode, hopf, amplitude, transcription=transcription, solver=solver, backend=backend)
    if not sol.success:
        return Branch(success=False, status="failed", message=sol.message, parameters=(hopf.parameter,), points=[],
                      arclength=np.zeros(0), bifurcations=[], user_points=[], ode=ode)
    return continuation(ode, sol, hopf.parameter, stop=stop, max_steps=max_steps, bounds=bounds, direction=sgn,
                        options=options, user_values=user_values, callback=callback)
