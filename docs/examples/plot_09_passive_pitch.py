"""
Your own wing: a passive pitch hinge on a tethered body
=======================================================

With ``ModelOptions(wing_pitch="passive")`` each wing pitches on a torsional spring in its hinge (stiffness
``wing_pitch_stiffness_uNmm_rad``, rest angle ``wing_pitch_rest_deg``, damping ``wing_pitch_damping_uNmm_ms_rad``)
instead of following the paper's prescribed psi(t); the stroke stays prescribed. On a body held upright at rest the
wing settles on a periodic pitch response, which :func:`flycas.tethered_pitch_response` computes (a periodic orbit of
the wing's pitch equation, checked by an independent CVODES integration).
"""

import matplotlib.pyplot as plt
import numpy as np

from flycas import FlyModel, FlyParams, ModelOptions, tethered_pitch_response
from flycas.pitch_analysis import pitch_inertia, pitch_natural_frequency_hz, stiffness_for_frequency

wing = FlyParams()
I_pitch, I_added = pitch_inertia(wing)
print(f"pitch moment of inertia {I_pitch:.4g} mg mm^2, added inertia of the air {I_added:.4g} mg mm^2")
k_500 = stiffness_for_frequency(wing, 500.0)       # the hinge whose natural frequency is twice the wing beat
print(f"k for a 500 Hz hinge: {k_500:.4f} uN mm/rad")

# %%
# The periodic pitch response for three hinges, against the paper's prescribed pitch: softer hinges pitch further;
# every one reverses its pitch before the stroke reverses (at t/T = 0.25 and 0.75).
passive = ModelOptions(wing_pitch="passive")
times = np.linspace(0, wing.period, 100, endpoint=False)
psi_paper = [float(FlyModel.build(ModelOptions()).wing_angles(t, wing.to_vector())[2]) for t in times]
fig, ax = plt.subplots(figsize=(6, 3.4))
ax.plot(times / wing.period, np.degrees(psi_paper), "k", label="prescribed (eq. 2.19)")
for k in (3.0, 6.0, 12.0):
    params = wing.with_values(wing_pitch_stiffness_uNmm_rad=k)
    r = tethered_pitch_response(params, passive, times_ms=times)
    print(f"k = {k:4.1f} uN mm/rad ({pitch_natural_frequency_hz(params):.0f} Hz): {r.message}; "
          f"pitch {np.degrees(r.psi.min()):.1f} .. {np.degrees(r.psi.max()):.1f} deg")
    ax.plot(times / wing.period, np.degrees(r.psi), label=f"passive, k = {k:g} uN mm/rad")
ax.set_xlabel("t / T")
ax.set_ylabel("wing pitch psi [deg]")
ax.legend(fontsize=8)
plt.show()
