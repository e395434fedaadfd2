"""Write tests/data/main_reference.json: numbers of the default model as computed by flycas before issue 18.

Run once at commit 08ce804 (main before the kinematics families, coefficient models and body aerodynamics); the
test ``tests/test_default_unchanged.py`` then checks that the default model still gives these numbers *bit for bit*
(exact float equality, serialised with repr).  Re-running it after issue 18 must reproduce the file unchanged.

    python benchmarks/main_reference.py tests/data/main_reference.json
"""

import json
import pathlib
import subprocess
import sys

import numpy as np

from flycas.model import FlyModel, ModelOptions
from flycas.orbit import Condition, MultipleShooting, Newton, PeriodicProblem, solve_orbit
from flycas.params import FlyParams
from flycas.free_flight import tethered_force

HERE = pathlib.Path(__file__).resolve().parents[1]


def _orbit(o):
    return {"success": o.success, "stroke_amplitude_deg": o.params.get("stroke_amplitude_deg"),
            "s0": [float(v) for v in o.s0], "multipliers": [[m.real, m.imag] for m in o.multipliers],
            "mean_vx": o.mean_vx, "mean_vz": o.mean_vz, "A_b_deg": o.A_b_deg, "delta_phi_deg": o.delta_phi_deg,
            "periodicity_residual": o.periodicity_residual}


def main(out):
    ref = json.loads((HERE / "tests" / "data" / "reference_rhs.json").read_text())
    model = FlyModel.build(ModelOptions())
    cases = ref["samples"]
    rows = []
    params = FlyParams()
    for case in cases[:8]:
        x, t = np.asarray(case["state"], dtype=float), float(case["t_ms"])
        rows.append({"x": list(map(float, x)), "t": t, "dx": [float(v) for v in model.eval_rhs(x, t, params)],
                     "joint_power": float(model.joint_power(x, t, params.to_vector())),
                     "power": float(model.power(x, t, params.to_vector()))})
    y = [0.1, -0.2, 0.05, 0.02, -0.03, 0.004]
    hover = PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))
    data = {
        "commit": subprocess.run(["git", "rev-parse", "HEAD"], cwd=HERE, capture_output=True, text=True).stdout.strip(),
        "rhs": rows,
        "rhs_long": {"y": y, "t": 0.7, "dy": [float(v) for v in model.eval_rhs_long(y, 0.7, params)]},
        "tethered_force": [float(v) for v in tethered_force(params, n_time=500).mean_force],
        "hover_vm": _orbit(solve_orbit(hover, MultipleShooting(20, 10), backend="vm")),
        "hover_c": _orbit(solve_orbit(hover, MultipleShooting(20, 10), backend="c")),
        "nominal_vm": _orbit(solve_orbit(PeriodicProblem(), MultipleShooting(20, 10), Newton(), backend="vm")),
    }
    pathlib.Path(out).write_text(json.dumps(data, indent=1))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else HERE / "tests" / "data" / "main_reference.json")
