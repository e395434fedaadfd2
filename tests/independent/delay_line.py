"""A second, independent implementation of the delayed controller: a latency-0 controller whose output passes
through L explicit delay states, as an explicit augmented nonlinear map simulated beat by beat.

Written from the controller's definition (flycas.control.controller's module docstring), not from
flycas.control.closed_loop or flycas.control.simulation: the command computed from the state at the start of beat k,

    c_k = K eps_k + K_I (E_k + T eps_theta,k),    E_{k+1} = E_k + T eps_theta,k,    eps_k = C (s_k - s*),

is queued, and the actuator in beat k moves from u_{k-1} to u_k = c_{k-L} (the queue's oldest entry).  Augmented
state z = (s, E, c_{k-1}, ..., c_{k-L}, u_{k-1}).  Only the fly's physics (the actuated model's right-hand side)
is shared with flycas; the beat is integrated here by its own CVODES instance.  Sensing at the Poincare section
(phase 0); actuator stroke_mean (internal gains: rad of stroke mean per rad of pitch etc.) or the pause (ms per rad
of pitch etc.: the user gains in ms/deg converted here, by 180/pi).

A fractional latency L = n + phi (0 < phi < 1) is written out in the same phase-0 beats, from the docstring's
timing (the command sensed at t_j = j T starts moving at t_j + L T and takes one beat): the ramp c_{j-1} -> c_j runs
over [(j + L) T, (j + L + 1) T], so beat m (from m T to (m + 1) T) holds the end of the ramp c_{m-n-2} -> c_{m-n-1}
(ramp fraction 1 - phi .. 1) over [m T, (m + phi) T] and the start of c_{m-n-1} -> c_{m-n} (0 .. 1 - phi) over the
rest; z = (s, E, c_{m-1}, ..., c_{m-n-2}).  (flycas instead starts its beats at the actuation phase and senses at
the offset frac(-L) into them: the two maps are conjugate, so they share their nonzero multipliers.)
"""

import math

import casadi as ca
import numpy as np

from flycas.control.actuators import ActuatedKinematics
from flycas.model import ModelOptions
from flycas.phase import simulation_rhs

DEG = math.pi / 180


class DelayLineLoop:
    """The augmented nonlinear map of the module docstring for one orbit (s* its state at phase 0)."""

    def __init__(self, orbit, gain_pitch, gain_pitch_rate, gain_pitch_integral, gain_velocity_x, latency,
                 backend="vm", rtol=1e-12, atol=1e-14, actuator="stroke_mean", pause_phase_deg=90.0,
                 pause_width_deg=30.0):
        assert latency >= 0 and actuator in ("stroke_mean", "pause")
        self.phi = float(latency) % 1.0
        self.L = int(latency // 1)
        self.pause = (math.radians(pause_phase_deg), math.radians(pause_width_deg))
        if actuator == "stroke_mean":
            # user units (deg of stroke mean per deg, per deg/ms, per deg ms, per m/s) -> internal (rad, mm/ms)
            self.K = np.array([gain_pitch, gain_pitch_rate, gain_velocity_x * DEG])
            self.K_I = gain_pitch_integral
        else:  # ms per deg, per deg/ms, per deg ms, per m/s -> ms per rad, per rad/ms, per rad ms, per m/s
            self.K = np.array([gain_pitch / DEG, gain_pitch_rate / DEG, gain_velocity_x])
            self.K_I = gain_pitch_integral / DEG
        self.T = orbit.params.period
        self.s_star = np.asarray(orbit.s0, float)
        self.pv = orbit.params.to_vector()
        opts = ModelOptions(**{**orbit.model, "kinematics": ActuatedKinematics(orbit.model_options.kinematics,
                                                                                   actuator)})
        g = simulation_rhs(opts, "longitudinal", backend)
        Sym = ca.SX if g.is_a("SXFunction") else ca.MX
        x, tau, p = Sym.sym("x", 6), Sym.sym("tau"), Sym.sym("p", g.size1_in(2))
        cvodes = {"abstol": atol, "reltol": rtol, "max_num_steps": 100000}
        dae = {"x": x, "t": tau, "p": p, "ode": g(x, tau, p)}
        self.F = ca.integrator("independent_beat", "cvodes", dae, 0.0, [1.0], cvodes)
        if self.phi:  # the two parts of a phase-0 beat, of lengths phi and 1 - phi
            self.F_end = ca.integrator("independent_ramp_end", "cvodes", dae, 0.0, [self.phi], cvodes)
            self.F_start = ca.integrator("independent_ramp_start", "cvodes", dae, 0.0, [1.0 - self.phi], cvodes)

    @property
    def n(self) -> int:
        return 4 + 1 + self.L + (2 if self.phi else 1)

    def _inputs(self, u_prev, u_cur, tau_a, t0):
        # parameter layout: model parameters, (u_prev, u_cur, tau_a, pause centre, pause width), t0
        return np.concatenate([self.pv, [u_prev, u_cur, tau_a, *self.pause, t0]])

    def beat(self, s, u_prev, u_cur):
        """One beat of the fly from the Poincare state s at phase 0 with the actuator going u_prev -> u_cur."""
        y0 = np.array([0.0, 0.0, s[2], s[0], s[1], s[3]])
        y1 = np.asarray(self.F(x0=y0, p=self._inputs(u_prev, u_cur, 0.0, 0.0))["xf"]).ravel()
        return np.array([y1[3], y1[4], y1[2], y1[5]])

    def split_beat(self, s, a, b, c):
        """One phase-0 beat of a fractional latency: until phi the ramp a -> b ends (the actuated model's time
        t = T .. (1 + phi) T with tau_a = phi: ramp fraction 1 - phi .. 1), then the ramp b -> c starts
        (t = phi T .. T)."""
        y = np.array([0.0, 0.0, s[2], s[0], s[1], s[3]])
        y = np.asarray(self.F_end(x0=y, p=self._inputs(a, b, self.phi, self.T))["xf"]).ravel()
        y = np.asarray(self.F_start(x0=y, p=self._inputs(b, c, self.phi, self.phi * self.T))["xf"]).ravel()
        return np.array([y[3], y[4], y[2], y[5]])

    def step(self, z):
        """The augmented map z_k -> z_{k+1}."""
        s, E = z[:4], z[4]
        eps = np.array([s[2], s[3], s[0]]) - np.array([self.s_star[2], self.s_star[3], self.s_star[0]])
        c = float(self.K @ eps + self.K_I * (E + self.T * eps[0]))
        E_next = E + self.T * eps[0]
        if self.phi:
            q = [c] + list(z[5:])  # c_m, c_{m-1}, ..., c_{m-n-2}
            n = self.L
            s_next = self.split_beat(s, q[n + 2], q[n + 1], q[n])
            return np.concatenate([s_next, [E_next], q[:n + 2]])
        queue, u_prev = list(z[5:5 + self.L]), z[5 + self.L]
        u = queue[-1] if self.L else c
        s_next = self.beat(s, u_prev, u)
        queue_next = ([c] + queue[:-1]) if self.L else []
        return np.concatenate([s_next, [E_next], queue_next, [u]])

    def start(self, pitch_offset_rad):
        z = np.zeros(self.n)
        z[:4] = self.s_star
        z[2] += pitch_offset_rad
        return z

    def jacobian(self, h_state=1e-5, h_ctrl=1e-5):
        """Central finite differences of :meth:`step` at the rest point (s*, 0, ..., 0).  With CVODES at rtol 1e-12
        the steps 1e-5 (scaled) keep truncation and integration noise near 1e-8; at rtol 1e-11 and steps 1e-6
        the noise reaches 1e-6."""
        z0 = self.start(0.0)
        scale = np.concatenate([[0.1, 0.1, 0.1, 0.02], np.ones(self.n - 4)])
        J = np.empty((self.n, self.n))
        for j in range(self.n):
            h = (h_state if j < 4 else h_ctrl) * scale[j]
            e = np.zeros(self.n)
            e[j] = h
            J[:, j] = (self.step(z0 + e) - self.step(z0 - e)) / (2 * h)
        return J
