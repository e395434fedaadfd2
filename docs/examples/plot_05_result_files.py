"""
Reading a sweep results file: figure 2(d) from the committed data
=================================================================

``flycas sweep fig2d --out fig2d.nc`` writes a CF netCDF file over the paper's grid (21 stroke amplitudes x 41 hinge
heights); ``docs/data/fig2d.nc`` is that file, committed. :func:`flycas.sweep.load` opens it as an
``xarray.Dataset``; every variable carries its units (and, in files written by flycas 0.2 or later, a CF long name:
:doc:`/reference/result_files`).
``docs/data/stability_boundary.nc`` is the Neimark-Sacker curve of ``flycas continue stability_boundary``.  Both
ship with flycas: :func:`flycas.problems.shipped_data` finds them from any directory.
"""

from flycas.problems import shipped_data
from flycas.sweep import load

ds = load(shipped_data("fig2d.nc"))                  # the committed docs/data/fig2d.nc, shipped with flycas
print(dict(ds.sizes))
print("variables:", list(ds.data_vars))
print("written by flycas", ds.attrs["flycas_version"], "; mean_vz in", ds["mean_vz"].attrs["units"])
print("failed points:", int(ds.attrs["n_failed"]))

# %%
# A value at one grid point, by label:
pt = ds.sel(stroke_amplitude_deg=70.0, hinge_height_mm=1.0)
print(f"phi_m = 70 deg, h = 1 mm: mean v_z = {float(pt['mean_vz']):.4f} m/s, "
      f"max|mu| = {float(pt['max_abs_multiplier']):.4f}")

# %%
# The best hinge height on the grid for each amplitude (the NLP of ``flycas optimize`` refines it between points):
best = ds["mean_vz"].idxmax("hinge_height_mm")
for a in (60.0, 70.0, 80.0, 90.0):
    print(f"phi_m = {a:.0f} deg: grid maximum of v_z at h = {float(best.sel(stroke_amplitude_deg=a)):.2f} mm")

# %%
# Figure 2(d), as ``flycas figure 2d --from docs/data/fig2d.nc --curve docs/data/stability_boundary.nc`` draws it
# (this block runs on its own):
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from flycas import plots  # noqa: E402
from flycas.problems import shipped_data  # noqa: E402
from flycas.sweep import load  # noqa: E402

ds = load(shipped_data("fig2d.nc"))
with xr.open_dataset(shipped_data("stability_boundary.nc")) as curve:
    fig = plots.fig2d(ds, curve=curve.load())
plt.show()
print("boundary crossings located along the chains:", ds.sizes["crossing"])
print("largest |mu| anywhere on the grid:", float(np.nanmax(ds["max_abs_multiplier"])))
