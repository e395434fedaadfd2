"""
From an equilibrium to its cycles: the Brusselator's Hopf point
===============================================================

u' = a - (b + 1) u + u^2 v, v' = b u - u^2 v has the equilibrium (a, b / a), which loses stability at the Hopf point
b = 1 + a^2 with frequency a. Continuing the equilibrium in b (:func:`flycas.periodic.continue_equilibria`) counts
the eigenvalues in the right half plane at every point and locates the Hopf point by Newton on its defining system,
with its first Lyapunov coefficient l1 (negative: supercritical, stable cycles). :func:`flycas.periodic.cycles_from_hopf`
starts the branch of cycles from the normal form and continues it.
"""

import matplotlib.pyplot as plt

from flycas.diagrams import equilibrium_diagram
from flycas.periodic import Collocation, continue_equilibria, cycles_from_hopf, solve_equilibrium
from flycas.periodic.examples import brusselator

ode = brusselator()                                   # parameters a, b
eq = solve_equilibrium(ode, {"a": 1.0, "b": 1.5}, guess=[1.2, 1.2])
branch = continue_equilibria(ode, eq, "b", stop=3.0)
print(branch.summary())

hopf = branch.hopf_points[0]
print(f"Hopf point b = {hopf.value:.12f} (exact 2), omega = {hopf.omega:.12f} (exact 1), "
      f"l1 = {hopf.l1:.6f} ({hopf.criticality})")

cycles = cycles_from_hopf(ode, hopf, stop=3.0, user_values=[2.5], transcription=Collocation(40, 5),
                          backend="vm")        # a 2-state ODE: CasADi's virtual machine is fast enough
print(cycles.message)
print(f"period at b = 2.5: {cycles.user_points[0]['solution'].period:.10f}")

# %%
# The bifurcation diagram: the equilibrium's u and the cycles' maximum and minimum of u over b, stable solid,
# unstable dashed, the Hopf point labelled HB.
fig = equilibrium_diagram(branch, [cycles], y="u", title="Brusselator, a = 1")
plt.show()
