"""
The first orbit: the model fly trimmed for hover
================================================

The fly of Noest & Wang (2018) at hinge height h = 1 mm, with the stroke amplitude as the free parameter that makes
the mean climb speed zero (the trim), solved as a periodic boundary-value problem by multiple shooting (20
intervals of 8 RK4 steps per wing beat) and IPOPT. This is ``flycas orbit hover``; the Floquet multipliers are the
eigenvalues of the monodromy matrix, beside them the paper's alpha = exp(mu - 1) (eq. 2.20).
"""

import numpy as np

from flycas import Condition, FlyParams, Ipopt, MultipleShooting, PeriodicProblem, solve_orbit

params = FlyParams().with_values(hinge_height_mm=1.0, stroke_amplitude_deg=70)
hover = PeriodicProblem(params, free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))
orbit = solve_orbit(hover, MultipleShooting(20, 8), Ipopt(), backend="vm")

print("converged and periodic (independent CVODES check):", orbit.success)
print(f"hover amplitude  {orbit.params.get('stroke_amplitude_deg'):.4f} deg")
print(f"mean climb speed {orbit.mean_vz:.2e} m/s, mean forward speed {orbit.mean_vx:.2e} m/s")
print("multipliers mu:       ", np.round(orbit.multipliers, 4))
print("paper's exp(mu - 1):  ", np.round(orbit.paper_alpha, 4))
print(f"max|mu| = {orbit.max_abs_multiplier:.4f}: {'stable' if orbit.stable else 'unstable'}")

# %%
# The orbit over one wing beat: the body pitch oscillates at the wing-beat frequency, with amplitude
# A_b = 2|Theta_1| and the phase Delta Phi by which it leads the stroke angle (figure 3 of the paper).
import matplotlib.pyplot as plt  # noqa: E402

t, states = orbit.t, orbit.states          # (n,) ms and (n, 6): x, z, theta_b, v_x, v_z, omega_y
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(8, 3.2), layout="constrained")
ax1.plot(t / orbit.period, np.degrees(states[:, 2]))
ax1.set_xlabel("time (wing beats)")
ax1.set_ylabel(r"body pitch $\theta_b$ (deg)")
ax1.set_title(f"A_b = {orbit.A_b_deg:.3f} deg, ΔΦ = {orbit.delta_phi_deg:.1f} deg", fontsize=9)
circle = np.exp(1j * np.linspace(0, 2 * np.pi, 200))
ax2.plot(circle.real, circle.imag, "k:", lw=0.8)
ax2.plot(orbit.multipliers.real, orbit.multipliers.imag, "o", color="C3")
ax2.set_aspect("equal")
ax2.set_xlabel("Re μ")
ax2.set_ylabel("Im μ")
ax2.set_title("Floquet multipliers and the unit circle", fontsize=9)
plt.show()

# %%
# An orbit is data: it writes to and reads from JSON (``flycas orbit hover --out hover.json``; every key is listed
# in the reference, :doc:`/reference/result_files`).
import pathlib  # noqa: E402
import tempfile  # noqa: E402

from flycas import PeriodicOrbit  # noqa: E402

path = pathlib.Path(tempfile.mkdtemp()) / "hover.json"
orbit.save(path)
again = PeriodicOrbit.load(path)
print(sorted(again.to_dict())[:8], "...")
print("same multipliers after the round trip:", np.allclose(again.multipliers, orbit.multipliers, rtol=0, atol=1e-15))
