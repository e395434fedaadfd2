"""Model parameters of the fly: morphology, wing kinematics, aerodynamic constants.

Every parameter has one *internal* value (mm, mg, ms, rad; see docs/MODEL.md) stored in a frozen dataclass field,
and one *user-facing* name that carries its unit (``hinge_height_mm``, ``stroke_amplitude_deg``, ...), used in
problem files, on the command line (``--set name=value``) and in result files.  The table :data:`SPECS` is the
single place where names, units, defaults and allowed ranges live.

The parameters flatten into a CasADi parameter vector ``p`` (internal units, order :data:`PARAM_NAMES`); the model's
exported functions take ``p`` as an input, so any subset of parameters can be made symbolic
(:func:`symbolic_vector`) for optimisation without rebuilding the model.

Defaults are the model fly of Noest & Wang (2018), sections 2.2-2.3.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
from dataclasses import dataclass, field, fields
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .errors import FlycasError

__all__ = [
    "ParamSpec",
    "SPECS",
    "PARAM_NAMES",
    "DESIGN_PARAMETERS",
    "Morphology",
    "WingKinematics",
    "Aerodynamics",
    "FlyParams",
    "symbolic_vector",
    "param_index",
    "ParamView",
    "WAVEFORM_ANGLES",
    "Waveforms",
    "coefficient_names",
    "coefficient_spec",
    "is_coefficient_name",
    "is_design_parameter",
]

_DEG = math.pi / 180.0


_INTERNAL_UNITS = {"deg": "rad", "Hz": "1/ms", "kg/m^3": "mg/mm^3", "m/s^2": "mm/ms^2"}


@dataclass(frozen=True)
class ParamSpec:
    """Description of one parameter.

    ``internal = user_value * scale``.  The allowed range applies to the *user* value; ``lo_open``/``hi_open``
    mark open ends.  ``integer_set`` restricts the value to a finite set (e.g. the deviation harmonic N).
    """

    name: str
    group: str
    field: str
    unit: str
    scale: float
    default: float
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    doc: str = ""
    integer_set: tuple[int, ...] | None = None
    designable: bool = True

    def range_text(self) -> str:
        if self.integer_set is not None:
            return "one of {" + ", ".join(str(v) for v in self.integer_set) + "}"
        lb = "(" if self.lo_open or math.isinf(self.lo) else "["
        rb = ")" if self.hi_open or math.isinf(self.hi) else "]"
        return f"{lb}{_fmt(self.lo)}, {_fmt(self.hi)}{rb}"

    @property
    def internal_unit(self) -> str:
        """The unit of the internal value (mm, mg, ms, rad): the user unit scaled by ``scale``."""
        return _INTERNAL_UNITS.get(self.unit, self.unit)

    @property
    def unit_text(self) -> str:
        """The unit for messages ('' for dimensionless parameters)."""
        return "" if self.unit == "1" else " " + self.unit

    def check(self, user_value: Any, where: str = "") -> float:
        """Validate a user value and return it as float; raise ``ValueError`` naming the parameter."""
        label = f"{where}{self.name}"
        if isinstance(user_value, bool) or not isinstance(user_value, (int, float, np.integer, np.floating)):
            raise FlycasError(
                f"{label} = {user_value!r}: expected a number in {self.range_text()}{self.unit_text}"
            )
        v = float(user_value)
        if not math.isfinite(v):
            raise FlycasError(f"{label} = {v!r} is not finite; allowed range {self.range_text()}{self.unit_text}")
        if self.integer_set is not None:
            if v not in self.integer_set:
                raise FlycasError(f"{label} = {user_value!r}: must be {self.range_text()}")
            return v
        bad_lo = v < self.lo or (self.lo_open and v == self.lo)
        bad_hi = v > self.hi or (self.hi_open and v == self.hi)
        if bad_lo or bad_hi:
            # the value with all its digits: 180.0000018 must not print as 180 next to the range (0, 180]
            raise FlycasError(
                f"{label} = {v:.15g}{self.unit_text} is outside the allowed range {self.range_text()}{self.unit_text}"
            )
        return v


def _fmt(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:g}"


def _s(name, group, fld, unit, scale, default, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False,
       doc="", integer_set=None, designable=True) -> ParamSpec:
    return ParamSpec(name, group, fld, unit, scale, default, lo, hi, lo_open, hi_open, doc, integer_set,
                     designable)


# The single source of truth for parameter names, units, defaults and ranges.
SPECS: tuple[ParamSpec, ...] = (
    # --- morphology (section 2.3) -------------------------------------------------------------------------
    _s("hinge_height_mm", "morphology", "hinge_height", "mm", 1.0, 1.0, -50.0, 50.0,
       doc="h: hinge height above the body COM along z_B (paper range [-2, 8] mm)"),
    _s("hinge_lateral_mm", "morphology", "hinge_lateral", "mm", 1.0, 0.36, 0.0, 50.0,
       doc="lateral offset of each hinge from the body's symmetry plane (hinges at y_B = -/+ this)"),
    _s("wing_com_span_mm", "morphology", "wing_com_span", "mm", 1.0, 0.87, 0.0, 50.0,
       doc="s_x: wing COM distance from the hinge along the span s_hat"),
    _s("wing_com_chord_mm", "morphology", "wing_com_chord", "mm", 1.0, 0.25, -50.0, 50.0,
       doc="s_y: wing COM distance from the hinge along the chord c_hat (towards the trailing edge)"),
    _s("body_mass_mg", "morphology", "body_mass", "mg", 1.0, 1.1, 0.0, math.inf, lo_open=True,
       doc="m_b: body mass"),
    _s("wing_mass_mg", "morphology", "wing_mass", "mg", 1.0, 3.6e-3, 0.0, math.inf, lo_open=True,
       doc="m_w: mass of one wing"),
    _s("body_length_mm", "morphology", "body_length", "mm", 1.0, 2.4, 0.0, math.inf, lo_open=True,
       doc="body ellipsoid length (full axis along z_B)"),
    _s("body_width_mm", "morphology", "body_width", "mm", 1.0, 1.2, 0.0, math.inf, lo_open=True,
       doc="body ellipsoid width (full axes along x_B and y_B)"),
    _s("wing_span_mm", "morphology", "wing_span", "mm", 1.0, 2.0, 0.0, math.inf, lo_open=True,
       doc="wing ellipsoid span (full axis along s_hat, 2a)"),
    _s("wing_chord_mm", "morphology", "wing_chord", "mm", 1.0, 1.0, 0.0, math.inf, lo_open=True,
       doc="maximal chord (full axis along c_hat, 2b); must not exceed the span"),
    _s("wing_thickness_mm", "morphology", "wing_thickness", "mm", 1.0, 0.1, 0.0, math.inf, lo_open=True,
       doc="maximal wing thickness (full axis along s_hat x c_hat)"),
    # --- wing kinematics (section 2.2, eqs 2.17-2.19, docs/MODEL.md sign of delta_psi) ----------------------------
    _s("stroke_amplitude_deg", "kinematics", "stroke_amplitude", "deg", _DEG, 70.0, 0.0, 180.0,
       lo_open=True, doc="phi_m: stroke amplitude"),
    _s("stroke_mean_deg", "kinematics", "stroke_mean", "deg", _DEG, 0.0, -90.0, 90.0,
       doc="phi_0: mean stroke angle (positive forward)"),
    _s("stroke_shape_K", "kinematics", "stroke_shape_K", "1", 1.0, 0.7, 0.0, 1.0, lo_open=True, hi_open=True,
       doc="K: stroke waveform, sinusoidal as K -> 0, triangular as K -> 1"),
    _s("deviation_amplitude_deg", "kinematics", "deviation_amplitude", "deg", _DEG, 0.0, 0.0, 90.0,
       hi_open=True, doc="theta_m: deviation amplitude out of the stroke plane"),
    _s("deviation_mean_deg", "kinematics", "deviation_mean", "deg", _DEG, 0.0, -90.0, 90.0,
       lo_open=True, hi_open=True, doc="theta_0: mean deviation angle"),
    _s("deviation_phase_deg", "kinematics", "deviation_phase", "deg", _DEG, 0.0, -360.0, 360.0,
       doc="delta_theta: deviation phase"),
    _s("deviation_harmonic_N", "kinematics", "deviation_harmonic_N", "1", 1.0, 1.0, integer_set=(1, 2),
       doc="N: deviation oscillations per stroke (1, or 2 for a figure-eight)", designable=False),
    _s("wing_pitch_amplitude_deg", "kinematics", "wing_pitch_amplitude", "deg", _DEG, 53.0, 0.0, 90.0,
       doc="psi_m: wing-pitch amplitude"),
    _s("wing_pitch_mean_deg", "kinematics", "wing_pitch_mean", "deg", _DEG, 90.0, 0.0, 180.0,
       doc="psi_0: mean wing pitch (90 deg = vertical wing, trailing edge down)"),
    _s("wing_pitch_phase_deg", "kinematics", "wing_pitch_phase", "deg", _DEG, 72.4, -360.0, 360.0,
       doc="delta_psi in psi = psi_0 + psi_m tanh(C sin(w t - delta_psi))/tanh C (docs/MODEL.md sign)"),
    _s("wing_pitch_shape_C", "kinematics", "wing_pitch_shape_C", "1", 1.0, 2.4, 0.0, 100.0, lo_open=True,
       doc="C: wing-pitch waveform, sinusoidal as C -> 0, step-like for large C"),
    _s("frequency_hz", "kinematics", "frequency", "Hz", 1e-3, 250.0, 0.0, 1e5, lo_open=True,
       doc="f: wing-beat frequency (internal unit 1/ms)"),
    # --- aerodynamics (section 2.1.1) ------------------------------------------------------------------------
    _s("C_T", "aerodynamics", "C_T", "1", 1.0, 1.5, 0.0, 100.0, doc="translational circulation coefficient"),
    _s("C_R", "aerodynamics", "C_R", "1", 1.0, math.pi, 0.0, 100.0, doc="rotational circulation coefficient"),
    _s("drag_A", "aerodynamics", "drag_A", "1", 1.0, 1.4, 0.0, 100.0, doc="drag coefficient A"),
    _s("drag_B", "aerodynamics", "drag_B", "1", 1.0, 1.0, 0.0, 100.0,
       doc="drag coefficient B (must not exceed A so that drag never pushes)"),
    _s("air_density_kg_m3", "aerodynamics", "air_density", "kg/m^3", 1e-3, 1.293, 0.0, 1e4,
       doc="rho: air density (internal unit mg/mm^3)"),
    _s("gravity_m_s2", "aerodynamics", "gravity", "m/s^2", 1e-3, 9.81, 0.0, 1e3,
       doc="g: gravitational acceleration (internal unit mm/ms^2)"),
    # --- body aerodynamics and an attached surface (issue 18; used only when ModelOptions.body enables them) ---
    _s("air_viscosity_Pa_s", "aerodynamics", "air_viscosity", "Pa s", 1.0, 1.81e-5, 0.0, 1.0, lo_open=True,
       doc="mu: dynamic viscosity of air (internal unit mg/(mm ms) = Pa s); 1.81e-5 Pa s at 20 C"),
    _s("body_drag_coefficient", "aerodynamics", "body_drag_coefficient", "1", 1.0, 0.0, 0.0, 100.0,
       doc="C_b: quasi-steady drag coefficient of the body ellipsoid on its projected area (0: no body drag)"),
    _s("surface_drag_area_mm2", "aerodynamics", "surface_drag_area", "mm^2", 1.0, 0.0, 0.0, 1e6,
       doc="C_D S: drag area of the attached surface, quadratic drag -rho/2 C_D S |u| u"),
    _s("surface_stokes_length_mm", "aerodynamics", "surface_stokes_length", "mm", 1.0, 0.0, 0.0, 1e6,
       doc="K: linear (low-Reynolds-number) drag -mu K u of the attached surface (sphere: 6 pi a)"),
    _s("surface_height_mm", "morphology", "surface_height", "mm", 1.0, 0.0, -100.0, 100.0,
       doc="z_s: position of the attached surface along the body axis z_B, from the body COM"),
)

PARAM_NAMES: tuple[str, ...] = tuple(s.name for s in SPECS)
"""User-facing parameter names, in the order of the parameter vector ``p``."""

DESIGN_PARAMETERS: tuple[str, ...] = tuple(s.name for s in SPECS if s.designable)
"""Parameters that may be symbolic (free in a BVP or an NLP)."""

_BY_NAME = {s.name: s for s in SPECS}
_BY_FIELD = {s.field: s for s in SPECS}


def param_index(name: str) -> int:
    """Index of a user-facing parameter name of :data:`SPECS` in the parameter vector ``p``.

    Waveform coefficients (``stroke_sin1``, ...) follow the SPECS entries at positions that depend on the series'
    orders: use :meth:`FlyParams.index` for them."""
    if is_coefficient_name(name):
        raise FlycasError(f"{name!r} is a waveform coefficient; its index depends on the Fourier orders: "
                         "use FlyParams.index(name)")
    return PARAM_NAMES.index(spec(name).name)


def spec(name: str) -> ParamSpec:
    """The :class:`ParamSpec` of a user-facing name; unknown names raise ``ValueError`` with a suggestion."""
    try:
        return _BY_NAME[name]
    except KeyError:
        if is_coefficient_name(name):
            return coefficient_spec(name)
        raise FlycasError(unknown_name_message(name, PARAM_NAMES, "parameter")) from None


def unknown_name_message(name: str, valid: Iterable[str], what: str) -> str:
    valid = list(valid)
    close = difflib.get_close_matches(str(name), valid, n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else f"; valid names: {', '.join(valid)}"
    return f"unknown {what} {name!r}{hint}"


def _group_fields(group: str) -> list[ParamSpec]:
    return [s for s in SPECS if s.group == group]


def _to_user(internal: float, sp: ParamSpec) -> float:
    """internal / scale, rounded to 12 decimals when that rounding converts back to exactly the same internal value
    (70 deg prints as 70.0, not 69.99999999999999, and the round trip user -> internal -> user is exact)."""
    v = internal / sp.scale
    if sp.scale != 1.0:
        r = float(np.round(v, 12))
        if r * sp.scale == internal:
            return r
    return float(v)


def _default(fld: str) -> float:
    sp = _BY_FIELD[fld]
    return sp.default * sp.scale


class _Validated:
    """Mixin: validate every field against :data:`SPECS` after construction."""

    def __post_init__(self) -> None:
        for f in fields(self):
            sp = _BY_FIELD[f.name]
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise FlycasError(
                    f"{sp.name}: expected a number in {sp.range_text()}{sp.unit_text}, got {value!r}"
                )
            user = float(value) / sp.scale
            # Compare degree ranges on a value rounded back from radians, so that e.g. 180 deg is exactly 180.
            if sp.scale != 1.0:
                user = float(np.round(user, 12))
            sp.check(user)
            object.__setattr__(self, f.name, float(value))
        self._check_cross()

    def _check_cross(self) -> None:  # pragma: no cover - overridden where needed
        pass


@dataclass(frozen=True)
class Morphology(_Validated):
    """Body and wing geometry and masses (section 2.3).  Lengths in mm, masses in mg.

    Attributes
    ----------
    hinge_height : float
        h, hinge height above the body COM along z_B [mm], allowed (-50, 50); paper range [-2, 8].
    hinge_lateral : float
        Lateral hinge offset; hinges at (0, -/+hinge_lateral, h) for the right/left wing [mm], >= 0.
    wing_com_span, wing_com_chord : float
        s_x, s_y: wing COM from the hinge along span and chord [mm].
    body_mass, wing_mass : float
        m_b and the mass of one wing m_w [mg], > 0.
    body_length, body_width : float
        Full axes of the body ellipsoid [mm], > 0 (semi-axes width/2, width/2, length/2 along x_B, y_B, z_B).
    wing_span, wing_chord, wing_thickness : float
        Full axes of the wing ellipsoid [mm], > 0, chord <= span.
    """

    hinge_height: float = _default("hinge_height")
    hinge_lateral: float = _default("hinge_lateral")
    wing_com_span: float = _default("wing_com_span")
    wing_com_chord: float = _default("wing_com_chord")
    body_mass: float = _default("body_mass")
    wing_mass: float = _default("wing_mass")
    body_length: float = _default("body_length")
    body_width: float = _default("body_width")
    wing_span: float = _default("wing_span")
    wing_chord: float = _default("wing_chord")
    wing_thickness: float = _default("wing_thickness")
    surface_height: float = _default("surface_height")

    def _check_cross(self) -> None:
        if self.wing_chord > self.wing_span:
            raise FlycasError(
                f"wing_chord_mm = {self.wing_chord:g} mm exceeds wing_span_mm = {self.wing_span:g} mm; "
                "the added-mass formulas (2.14-2.16) need chord <= span"
            )

    @property
    def total_mass(self) -> float:
        """m_t = m_b + 2 m_w [mg]."""
        return self.body_mass + 2.0 * self.wing_mass


@dataclass(frozen=True)
class WingKinematics(_Validated):
    """Prescribed wing motion relative to the body (eqs 2.17-2.19 with the docs/MODEL.md sign of delta_psi).

    Angles in rad, frequency in 1/ms (= kHz)::

        phi(t)   = phi_0 + phi_m asin(K sin wt) / asin K
        theta(t) = theta_0 + theta_m cos(N wt + delta_theta)
        psi(t)   = psi_0 + psi_m tanh(C sin(wt - delta_psi)) / tanh C,   w = 2 pi f
    """

    stroke_amplitude: float = _default("stroke_amplitude")
    stroke_mean: float = _default("stroke_mean")
    stroke_shape_K: float = _default("stroke_shape_K")
    deviation_amplitude: float = _default("deviation_amplitude")
    deviation_mean: float = _default("deviation_mean")
    deviation_phase: float = _default("deviation_phase")
    deviation_harmonic_N: float = _default("deviation_harmonic_N")
    wing_pitch_amplitude: float = _default("wing_pitch_amplitude")
    wing_pitch_mean: float = _default("wing_pitch_mean")
    wing_pitch_phase: float = _default("wing_pitch_phase")
    wing_pitch_shape_C: float = _default("wing_pitch_shape_C")
    frequency: float = _default("frequency")

    @property
    def period(self) -> float:
        """Wing-beat period T = 1/f [ms]."""
        return 1.0 / self.frequency

    @property
    def omega(self) -> float:
        """Angular wing-beat frequency 2 pi f [rad/ms]."""
        return 2.0 * math.pi * self.frequency


@dataclass(frozen=True)
class Aerodynamics(_Validated):
    """Quasi-steady force constants (section 2.1.1) and the environment.

    ``air_density`` in mg/mm^3 (1.293 kg/m^3 = 1.293e-3 mg/mm^3); ``gravity`` in mm/ms^2 (9.81 m/s^2 = 9.81e-3).
    """

    C_T: float = _default("C_T")
    C_R: float = _default("C_R")
    drag_A: float = _default("drag_A")
    drag_B: float = _default("drag_B")
    air_density: float = _default("air_density")
    gravity: float = _default("gravity")
    air_viscosity: float = _default("air_viscosity")
    body_drag_coefficient: float = _default("body_drag_coefficient")
    surface_drag_area: float = _default("surface_drag_area")
    surface_stokes_length: float = _default("surface_stokes_length")

    def _check_cross(self) -> None:
        if self.drag_B > self.drag_A:
            raise FlycasError(
                f"drag_B = {self.drag_B:g} exceeds drag_A = {self.drag_A:g}; the drag coefficient "
                "A - B cos 2 alpha would become negative"
            )


# --- Fourier waveform coefficients (the Fourier kinematics family, flycas.kinematics_families) ------------------
WAVEFORM_ANGLES: tuple[str, ...] = ("stroke", "deviation", "wing_pitch")
"""The wing angles phi, theta, psi, by the prefixes of their waveform-coefficient names."""

COEFFICIENT_LIMIT = 10.0
"""Allowed magnitude of a waveform coefficient (dimensionless: a multiple of the angle's amplitude)."""

_COEF_RE = re.compile(r"^(stroke|deviation|wing_pitch)_(cos|sin)([1-9][0-9]*)$")
_ANGLE_SYMBOL = {"stroke": "phi", "deviation": "theta", "wing_pitch": "psi"}


def is_coefficient_name(name) -> bool:
    """Whether ``name`` is a waveform coefficient, ``<angle>_cos<k>`` or ``<angle>_sin<k>`` (k >= 1)."""
    return isinstance(name, str) and _COEF_RE.match(name) is not None


def _parse_coefficient(name: str) -> tuple[str, str, int]:
    m = _COEF_RE.match(name)
    if m is None:
        raise FlycasError(f"{name!r} is not a waveform coefficient name (expected e.g. stroke_sin1, wing_pitch_cos3)")
    return m.group(1), m.group(2), int(m.group(3))


def coefficient_names(angle: str, order: int) -> tuple[str, ...]:
    """Names of the coefficients of one angle's series in vector order: cos1, sin1, cos2, sin2, ..."""
    if angle not in WAVEFORM_ANGLES:
        raise FlycasError(f"angle {angle!r}: expected one of {WAVEFORM_ANGLES}")
    return tuple(f"{angle}_{kind}{k}" for k in range(1, int(order) + 1) for kind in ("cos", "sin"))


def coefficient_spec(name: str) -> ParamSpec:
    """The :class:`ParamSpec` of a waveform coefficient (dimensionless, in [-COEFFICIENT_LIMIT, COEFFICIENT_LIMIT])."""
    angle, kind, k = _parse_coefficient(name)
    sym = _ANGLE_SYMBOL[angle]
    return ParamSpec(name, "waveform", name, "1", 1.0, 0.0, -COEFFICIENT_LIMIT, COEFFICIENT_LIMIT,
                     doc=f"Fourier coefficient of {kind}({k} w t) in {sym} = {sym}_0 + {sym}_m sum_k (...), "
                         f"a multiple of the amplitude {sym}_m")


def is_design_parameter(name: str) -> bool:
    """Whether a parameter may be symbolic (free in a BVP, a sweep axis, a design variable of an NLP)."""
    return name in DESIGN_PARAMETERS or is_coefficient_name(name)


@dataclass(frozen=True)
class Waveforms:
    """Fourier coefficients of the wing-angle waveforms of the Fourier kinematics family (dimensionless).

    Each angle is ``mean + amplitude * sum_{k=1}^{n} (cos_k cos(k w t) + sin_k sin(k w t))`` with the mean and
    amplitude of :class:`WingKinematics` (e.g. phi_0 and phi_m); the coefficients are stored per angle as
    ``(cos_1, sin_1, cos_2, sin_2, ..., cos_n, sin_n)``, so the order n of a series is half its length.  In the
    parameter vector they follow the :data:`SPECS` entries: stroke, then deviation, then wing pitch.  Empty
    series (the default) belong to the paper's family, which has no coefficients.
    """

    stroke: tuple[float, ...] = ()
    deviation: tuple[float, ...] = ()
    wing_pitch: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for angle in WAVEFORM_ANGLES:
            raw = getattr(self, angle)
            if isinstance(raw, (str, bytes)) or not hasattr(raw, "__len__"):
                raise FlycasError(f"{angle} waveform coefficients: expected a sequence of numbers, got {raw!r}")
            vals = []
            names = coefficient_names(angle, len(raw) // 2 + 1)
            for i, x in enumerate(raw):
                if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
                    raise FlycasError(f"{names[i]} = {x!r}: expected a number in "
                                     f"[{-COEFFICIENT_LIMIT:g}, {COEFFICIENT_LIMIT:g}]")
                x = float(x)
                if not (math.isfinite(x) and abs(x) <= COEFFICIENT_LIMIT):
                    raise FlycasError(f"{names[i]} = {x!r} is outside the allowed range "
                                     f"[{-COEFFICIENT_LIMIT:g}, {COEFFICIENT_LIMIT:g}]")
                vals.append(x)
            if len(vals) % 2:
                raise FlycasError(f"{angle} waveform coefficients: expected pairs (cos_k, sin_k), got {len(vals)} "
                                 "values")
            object.__setattr__(self, angle, tuple(vals))

    @property
    def orders(self) -> tuple[int, int, int]:
        """Harmonic orders (n_stroke, n_deviation, n_wing_pitch)."""
        return tuple(len(getattr(self, a)) // 2 for a in WAVEFORM_ANGLES)

    def names(self) -> tuple[str, ...]:
        """Coefficient names in parameter-vector order."""
        return sum((coefficient_names(a, n) for a, n in zip(WAVEFORM_ANGLES, self.orders)), ())

    def values(self) -> tuple[float, ...]:
        """Coefficient values in parameter-vector order."""
        return sum((getattr(self, a) for a in WAVEFORM_ANGLES), ())

    def get(self, name: str) -> float:
        angle, kind, k = _parse_coefficient(name)
        series = getattr(self, angle)
        if k > len(series) // 2:
            raise FlycasError(_order_message(name, angle, len(series) // 2))
        return series[2 * (k - 1) + (kind == "sin")]

    def replaced(self, updates: Mapping[str, float]) -> "Waveforms":
        """A copy with some coefficients (by name) replaced; the orders do not change."""
        series = {a: list(getattr(self, a)) for a in WAVEFORM_ANGLES}
        for name, value in updates.items():
            angle, kind, k = _parse_coefficient(name)
            if k > len(series[angle]) // 2:
                raise FlycasError(_order_message(name, angle, len(series[angle]) // 2))
            series[angle][2 * (k - 1) + (kind == "sin")] = value
        return Waveforms(**series)

    @classmethod
    def zeros(cls, orders: Sequence[int]) -> "Waveforms":
        """All-zero series of the given orders (n_stroke, n_deviation, n_wing_pitch)."""
        orders = _check_orders(orders)
        return cls(**{a: (0.0,) * (2 * n) for a, n in zip(WAVEFORM_ANGLES, orders)})


def _check_orders(orders) -> tuple[int, int, int]:
    orders = tuple(orders)
    if len(orders) != 3 or not all(isinstance(n, (int, np.integer)) and not isinstance(n, bool) and 0 <= n <= 1000
                                   for n in orders):
        raise FlycasError(f"orders = {orders!r}: expected three integers in [0, 1000] (stroke, deviation, "
                         "wing pitch)")
    return tuple(int(n) for n in orders)


def _order_message(name: str, angle: str, order: int) -> str:
    return (f"{name}: the {angle} series has order {order} (coefficients k = 1..{order}); give the family a "
            f"higher order ([kinematics] orders, or FlyParams.with_waveforms)")


_GROUPS = {"morphology": Morphology, "kinematics": WingKinematics, "aerodynamics": Aerodynamics}


@dataclass(frozen=True)
class FlyParams:
    """All model parameters.  ``FlyParams()`` is the model fly of the paper.

    ``waveform`` holds the coefficients of the Fourier kinematics family (empty for the paper's family); they are
    parameters like any other (``stroke_sin1``, ``wing_pitch_cos3``: see :class:`Waveforms`), placed after the
    :data:`SPECS` entries in the parameter vector.

    Examples
    --------
    >>> from flycas.params import SPECS, FlyParams
    >>> p = FlyParams().with_values(hinge_height_mm=2.0, stroke_amplitude_deg=80)
    >>> round(p.kinematics.stroke_amplitude, 6)
    1.396263
    >>> p.to_dict()["hinge_height_mm"]
    2.0
    >>> q = p.with_waveforms(stroke=(0.0, 1.0))          # phi = phi_0 + phi_m sin(w t)
    >>> q.get("stroke_sin1"), q.index("stroke_sin1") == len(SPECS) + 1
    (1.0, True)
    """

    morphology: Morphology = field(default_factory=Morphology)
    kinematics: WingKinematics = field(default_factory=WingKinematics)
    aerodynamics: Aerodynamics = field(default_factory=Aerodynamics)
    waveform: Waveforms = field(default_factory=Waveforms)

    def __post_init__(self) -> None:
        for name, cls in (("morphology", Morphology), ("kinematics", WingKinematics),
                          ("aerodynamics", Aerodynamics), ("waveform", Waveforms)):
            if not isinstance(getattr(self, name), cls):
                raise FlycasError(f"FlyParams.{name} must be a {cls.__name__}, got {type(getattr(self, name))}")

    # --- user-facing names ------------------------------------------------------------------------------------
    @property
    def param_names(self) -> tuple[str, ...]:
        """The user-facing names of this parameter set's vector, in order (:data:`PARAM_NAMES`, then the waveform
        coefficients)."""
        return PARAM_NAMES + self.waveform.names()

    def get(self, name: str) -> float:
        """Value of a parameter by its user-facing name, in user units."""
        if is_coefficient_name(name):
            return self.waveform.get(name)
        sp = spec(name)
        return _to_user(getattr(getattr(self, sp.group), sp.field), sp)

    def index(self, name: str) -> int:
        """Index of a parameter (SPECS entry or waveform coefficient) in this parameter set's vector."""
        if is_coefficient_name(name):
            names = self.waveform.names()
            if name not in names:
                angle, _, _ = _parse_coefficient(name)
                raise FlycasError(_order_message(name, angle, self.waveform.orders[WAVEFORM_ANGLES.index(angle)]))
            return len(SPECS) + names.index(name)
        return param_index(name)

    def to_dict(self) -> dict[str, float]:
        """Every parameter by its user-facing name, in user units (JSON-ready)."""
        out = {}
        for sp in SPECS:
            v = _to_user(getattr(getattr(self, sp.group), sp.field), sp)
            out[sp.name] = int(v) if sp.integer_set is not None else float(v)
        out.update(zip(self.waveform.names(), self.waveform.values()))
        return out

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], where: str = "") -> "FlyParams":
        """Build from user-facing names (missing ones take their defaults).

        Waveform coefficients set the orders of their series to the largest harmonic named (missing lower
        harmonics are 0)."""
        values = dict(values)
        orders = [0, 0, 0]
        for name in values:
            if is_coefficient_name(name):
                angle, _, k = _parse_coefficient(name)
                i = WAVEFORM_ANGLES.index(angle)
                orders[i] = max(orders[i], k)
        base = cls(waveform=Waveforms.zeros(orders)) if any(orders) else cls()
        return base.with_values(_where=where, **values)

    def with_values(self, _where: str = "", **user_values: Any) -> "FlyParams":
        """A copy with some parameters replaced, given by user-facing name in user units.

        Raises ``ValueError`` naming the parameter for an unknown name, a non-number or an out-of-range value.
        Waveform coefficients must lie within the current orders (see :meth:`with_waveforms`).
        """
        updates: dict[str, dict[str, float]] = {g: {} for g in _GROUPS}
        coefs: dict[str, float] = {}
        for name, value in user_values.items():
            if is_coefficient_name(name):
                coefs[name] = coefficient_spec(name).check(value, where=_where)
                continue
            if name not in _BY_NAME:
                raise FlycasError(_where + unknown_name_message(name, PARAM_NAMES, "parameter"))
            sp = _BY_NAME[name]
            v = sp.check(value, where=_where)
            updates[sp.group][sp.field] = v * sp.scale
        groups = {g: dataclasses.replace(getattr(self, g), **u) if u else getattr(self, g)
                  for g, u in updates.items()}
        try:
            waveform = self.waveform.replaced(coefs) if coefs else self.waveform
        except ValueError as err:
            raise FlycasError(_where + str(err)) from None
        return FlyParams(**groups, waveform=waveform)

    def with_waveforms(self, stroke=None, deviation=None, wing_pitch=None) -> "FlyParams":
        """A copy with whole waveform series replaced (this may change their orders); None keeps a series."""
        w = self.waveform
        new = {a: getattr(w, a) if s is None else tuple(s)
               for a, s in zip(WAVEFORM_ANGLES, (stroke, deviation, wing_pitch))}
        return dataclasses.replace(self, waveform=Waveforms(**new))

    # --- parameter vector -------------------------------------------------------------------------------------
    def to_vector(self) -> np.ndarray:
        """The parameter vector ``p`` (internal units, order :attr:`param_names`), shape (n_p,)."""
        base = [getattr(getattr(self, sp.group), sp.field) for sp in SPECS]
        return np.array(base + list(self.waveform.values()), dtype=float)

    @classmethod
    def from_vector(cls, p: Sequence[float] | np.ndarray, orders: Sequence[int] = (0, 0, 0)) -> "FlyParams":
        """Inverse of :meth:`to_vector` for waveform series of the given orders (validates every entry)."""
        orders = _check_orders(orders)
        arr = np.asarray(p, dtype=float).ravel()
        n_p = len(SPECS) + 2 * sum(orders)
        if arr.shape != (n_p,):
            raise FlycasError(f"parameter vector has {arr.size} entries, expected {n_p}"
                             + (f" ({len(SPECS)} + waveform coefficients of orders {orders})" if any(orders) else ""))
        groups: dict[str, dict[str, float]] = {g: {} for g in _GROUPS}
        for sp, v in zip(SPECS, arr):
            groups[sp.group][sp.field] = float(v)
        tail = list(arr[len(SPECS):])
        series = {}
        for a, n in zip(WAVEFORM_ANGLES, orders):
            series[a], tail = tuple(tail[: 2 * n]), tail[2 * n:]
        return cls(**{g: _GROUPS[g](**kw) for g, kw in groups.items()}, waveform=Waveforms(**series))

    def with_vector(self, p: Sequence[float] | np.ndarray) -> "FlyParams":
        """The parameter set of a vector laid out like this one's (same waveform orders)."""
        return FlyParams.from_vector(p, self.waveform.orders)

    @property
    def total_mass(self) -> float:
        return self.morphology.total_mass

    @property
    def period(self) -> float:
        return self.kinematics.period


def symbolic_vector(params: FlyParams, free: Sequence[str], sym=None):
    """A parameter vector in which the parameters named in ``free`` are CasADi symbols.

    Parameters
    ----------
    params : FlyParams
        Values of the fixed parameters.
    free : sequence of str
        User-facing names of the parameters to make symbolic (design parameters or waveform coefficients).
    sym : casadi.SX or casadi.MX class, optional
        Symbol type (default ``casadi.SX``).

    Returns
    -------
    p : casadi SX/MX, shape (n_p, 1)
        The parameter vector, numbers in the fixed slots and symbols (internal units) in the free ones.
    z : casadi SX/MX, shape (len(free), 1)
        The free symbols, in the order of ``free``.
    """
    import casadi as ca

    sym = ca.SX if sym is None else sym
    free = list(free)
    for name in free:
        spec(name)
        if not is_design_parameter(name):
            raise FlycasError(f"parameter {name!r} cannot be symbolic (allowed: {', '.join(DESIGN_PARAMETERS)} and "
                             "waveform coefficients)")
    if len(set(free)) != len(free):
        raise FlycasError(f"free parameters must be distinct, got {free}")
    z = sym.sym("z", len(free))
    values = params.to_vector()
    slots = {params.index(n): k for k, n in enumerate(free)}
    entries = [z[slots[i]] if i in slots else values[i] for i in range(len(values))]
    return ca.vertcat(*entries), z


class ParamView:
    """Attribute access to the entries of a (symbolic or numeric) parameter vector by internal field name.

    ``ParamView(p).hinge_height`` is ``p[index of hinge_height_mm]``, in internal units.  Used while building the
    symbolic model so that equations read like the paper.  Entries after the :data:`SPECS` ones are the waveform
    coefficients (:attr:`waveform_coefficients`), laid out by the kinematics family that reads them.
    """

    __slots__ = ("_p",)

    def __init__(self, p) -> None:
        n = p.numel() if hasattr(p, "numel") else len(p)
        if n < len(SPECS):
            raise FlycasError(f"parameter vector has {n} entries, expected at least {len(SPECS)}")
        self._p = p

    def __getattr__(self, name: str):
        try:
            sp = _BY_FIELD[name]
        except KeyError:
            raise AttributeError(name) from None
        return self._p[PARAM_NAMES.index(sp.name)]

    @property
    def n(self) -> int:
        """Length of the parameter vector."""
        return self._p.numel() if hasattr(self._p, "numel") else len(self._p)

    def waveform_coefficients(self, offset: int, count: int):
        """``count`` waveform coefficients starting ``offset`` entries after the SPECS entries (a list)."""
        if offset < 0 or count < 0 or len(SPECS) + offset + count > self.n:
            raise FlycasError(f"waveform coefficients {offset}..{offset + count} are beyond the parameter vector "
                             f"({self.n - len(SPECS)} coefficients)")
        return [self._p[len(SPECS) + offset + i] for i in range(count)]

    @property
    def omega(self):
        """2 pi f [rad/ms]."""
        return 2.0 * math.pi * self.frequency

    @property
    def total_mass(self):
        return self.body_mass + 2.0 * self.wing_mass
