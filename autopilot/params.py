"""The parameter registry: every controller, mode and failsafe setting as a named, bounded number.

Pure apart from the file it persists to. Names are at most 16 characters (MAVLink's `param_id`) and keep their
index (definition order) across runs. Values are validated (finite, within bounds, whole for integer
parameters) before they are stored; a refused value leaves the registry as it was. The file is ArduPilot's
`.parm` text (one `NAME VALUE` per line, `#` comments), so MAVProxy's `param load` reads it too.
"""

import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autopilot.control import ControlSettings
from autopilot.gcs_link import buttons
from autopilot.limits import FENCE_ACTIONS, Limits
from sim.wire.names import CONTROLLERS

__all__ = [
    "STREAM_RATE_DEFAULTS_HZ",
    "ParamDef",
    "Params",
    "apply_params",
    "definitions",
    "params_for_core",
]

NAME_MAX_CHARS = 16
Q_NAMES = ("X", "Y", "Z", "ROLL", "PITCH", "YAW", "U", "V", "W", "P", "Q", "R")  # order of x12
SKIP_BAROMETER_CHECK = 1 << 1  # ARMING_SKIPCHK's Barometer bit: the only one of its checks Tidehold has
GCS_ACTIONS = "0 none, 1 warn, 2 disarm, 3 depth hold, 4 surface"  # ArduSub's (gcs_link/failsafe.py)
# ArduSub's SR0_<group> stream rates [Hz] and Tidehold's defaults, the default rate of each group's fastest
# message (gcs_link/streams.py STREAM_GROUPS: which messages each group carries); ArduSub's range.
STREAM_RATE_DEFAULTS_HZ = {
    "RAW_SENS": 2,
    "EXT_STAT": 2,
    "RC_CHAN": 5,
    "RAW_CTRL": 0,
    "POSITION": 10,
    "EXTRA1": 10,
    "EXTRA2": 4,
    "EXTRA3": 2,
    "PARAMS": 0,
    "ADSB": 0,
}
STREAM_RATE_MAX_HZ = 50


@dataclass(frozen=True)
class ParamDef:
    """One parameter: name (≤ 16 chars), default, inclusive bounds, whether whole, unit and meaning."""

    name: str
    default: float
    min: float
    max: float
    integer: bool = False
    units: str = ""
    description: str = ""
    restart: bool = False  # takes effect at the next start only
    values: tuple[int, ...] = ()  # the only values allowed (empty: any within the bounds)


@dataclass(frozen=True)
class FieldParam:
    """A parameter that is one field of a settings record (`ControlSettings`, `Limits`): its definition and
    the conversion each way (field value -> parameter value, parameter value -> field value). `index`
    picks one element of a tuple field."""

    name: str
    field: str
    min: float
    max: float
    integer: bool = False
    units: str = ""
    description: str = ""
    to_param: Callable[[Any], float] = float
    from_param: Callable[[float], Any] = float
    index: int | None = None

    def definition(self, record) -> ParamDef:
        """This parameter, defaulting to `record`'s field."""
        value = getattr(record, self.field)
        value = value if self.index is None else value[self.index]
        return ParamDef(
            self.name, self.to_param(value), self.min, self.max, self.integer, self.units, self.description
        )


def fields_from(table: tuple[FieldParam, ...], value: Callable[[str], float]) -> dict[str, Any]:
    """The record fields that the parameters of `table` set, given each parameter's value."""
    fields: dict[str, Any] = {}
    for p in table:
        v = p.from_param(value(p.name))
        if p.index is None:
            fields[p.field] = v
        else:
            fields.setdefault(p.field, []).append(v)  # a tuple field's elements come in index order
    return {k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()}


# The tuning parameters and the ControlSettings field each one is.
SETTINGS_PARAMS = (
    *(
        FieldParam(f"LQR_Q_{axis}", "q_diag", 0.0, 1e9, description=f"LQR state weight Q on {axis.lower()}",
                   index=i)
        for i, axis in enumerate(Q_NAMES)
    ),
    FieldParam("LQR_R", "r_weight", 1e-9, 1e6, description="LQR input weight (R = LQR_R I)"),
    FieldParam("SMC_C", "smc_c", 0.01, 100.0, units="s", description="SMC surface s = e + c nu"),
    FieldParam("SMC_RHO", "smc_rho", 0.0, 100.0, description="SMC switching gain rho"),
    FieldParam(
        "SMC_BLAYER", "smc_boundary_layer", 0.0, 10.0, description="SMC boundary layer (0: sign)"
    ),
    # The reference's separation takes det() of the square window: 12 rows for the 12-state.
    FieldParam(
        "COC_WINDOW", "coc_window", 12, 12, True, description="COC window rows (fixed: 12)", from_param=int
    ),
    FieldParam(
        "COC_DET_LOG10", "coc_det_threshold", -300.0, 300.0,
        description="COC switch threshold: log10 of det(L)",
        to_param=math.log10, from_param=lambda v: 10.0**v,
    ),
    # coc (docs/coc.md); its c and ρ are SMC_C and SMC_RHO
    FieldParam(
        "COC_BLAYER", "coc_boundary_layer", 1e-4, 100.0, units="m",
        description="coc: boundary layer of its disturbance branch",
    ),
    FieldParam(
        "COC_SAMPLES", "coc_samples", 2.0, 1e5, units="steps",
        description="coc: window of its residual statistics",
    ),
    FieldParam(
        "COC_MEMORY", "coc_memory", 2.0, 1e6, units="steps",
        description="coc: longest time constant of its estimate",
    ),
    FieldParam(
        "COC_Z_ON", "coc_z_on", 0.0, 100.0, units="sigma",
        description="coc: estimate used from this many std errors",
    ),
    FieldParam(
        "COC_Z_FULL", "coc_z_full", 0.01, 100.0, units="sigma",
        description="coc: estimate used fully from this many std errors",
    ),
    FieldParam(
        "COC_FLOOR", "coc_floor", 1e-6, 1.0,  # 0 would leave z = |d̂| / σ undefined on a quiet axis
        description="coc: residual resolution, share of full stick",
    ),
    FieldParam(
        "COC_SPLIT", "coc_split", 0, 1, True,
        description="coc: 1 split e (default), 0 LQR + estimate only", from_param=bool,
    ),
    FieldParam(
        "POS_LEASH_M", "position_leash_m", 0.0, 1e4, units="m",
        description="largest position error shown to the controller (0: none)",
        to_param=lambda m: m if math.isfinite(m) else 0.0, from_param=lambda v: v or math.inf,
    ),
)

# The limits of `autopilot.limits` (ArduSub's names and units where it has them) and the Limits field of each.
LIMIT_PARAMS = (
    FieldParam(
        "FENCE_ENABLE", "enabled", 0, 1, True, description="limits checked (0: only float32 range)",
        from_param=bool,
    ),
    FieldParam(
        "FENCE_ALT_MIN", "max_depth_m", -1.1e4, 0.0, units="m", description="deepest target, < 0",
        to_param=lambda m: -m, from_param=lambda v: -v,
    ),
    FieldParam("FENCE_RADIUS", "fence_radius_m", 1.0, 1e5, units="m", description="fence round home"),
    FieldParam(
        "FENCE_ACTION", "action", 0, 3, True,
        description="on a breach: " + ", ".join(f"{k} {v}" for k, v in FENCE_ACTIONS.items()),
        from_param=int,
    ),
    FieldParam(
        "SURFACE_DEPTH", "surface_depth_m", -100, 0, units="cm",
        description="shallowest target (default: the preset's hull top at the surface)",
        to_param=lambda m: -100 * m, from_param=lambda v: -v / 100,
    ),
    FieldParam(
        "SURFACE_MAX_THR", "surface_max_throttle", 0.0, 1.0,
        description="upward thrust share left at the surface, depth hold (1: none taken)",
    ),
    FieldParam(
        "SETPT_MAX_DIST_M", "max_setpoint_m", 0, 1e5, units="m", description="largest jump, 0 any"
    ),
    FieldParam(
        "WPNAV_SPEED", "max_speed_m_s", 1.0, 1e3, units="cm/s", description="velocity cap",
        to_param=lambda m_s: 100 * m_s, from_param=lambda v: v / 100,
    ),
)


DEFAULT_LIMITS = Limits()


def definitions(
    settings: ControlSettings,
    controller: str,
    acceptance_radius_m: float = 0.5,
    depth_rate_m_s: float = 0.5,
    blend_s: float = 1.0,
    limits: Limits = DEFAULT_LIMITS,
) -> list[ParamDef]:
    """The autopilot's parameters, defaulting to the given controller tuning, core settings and limits."""
    return [
        ParamDef(
            "CTRL_TYPE",
            CONTROLLERS.index(controller),
            0,
            len(CONTROLLERS) - 1,
            True,
            description="controller: " + ", ".join(f"{i} {n}" for i, n in enumerate(CONTROLLERS)),
        ),
        ParamDef(
            "CTRL_BLEND_S", blend_s, 0.0, 10.0, units="s", description="crossfade on a controller change"
        ),
        *(p.definition(settings) for p in SETTINGS_PARAMS),
        ParamDef(
            "THR_MIN_N",
            0.0,
            -1e6,
            0.0,
            units="N",
            restart=True,
            description="thruster reverse limit (0: the preset's)",
        ),
        ParamDef(
            "THR_MAX_N",
            0.0,
            0.0,
            1e6,
            units="N",
            restart=True,
            description="thruster forward limit (0: the preset's)",
        ),
        ParamDef("FS_SIM_TMO_S", 0.5, 0.05, 60.0, units="s", description="sim link silence before failsafe"),
        ParamDef(
            "FS_PILOT_TMO_S",
            3.0,
            0.1,
            60.0,
            units="s",
            description="pilot input silence before sticks go neutral",
        ),
        ParamDef("FS_GCS_ENABLE", 2, 0, 4, True, description="GCS heartbeat lost: " + GCS_ACTIONS),
        ParamDef("FS_GCS_TIMEOUT", 5.0, 0.1, 120.0, units="s", description="GCS heartbeat silence before it"),
        ParamDef("SYSID_MYGCS", 255, 1, 255, True, description="the GCS FS_GCS_* hears, whose sticks count"),
        ParamDef("AUTO_RESUME", 0, 0, 1, True, description="after a restart in AUTO: 0 hold, 1 resume"),
        ParamDef("FS_PILOT_INPUT", 1, 0, 2, True, description="pilot input lost: 0 none, 1 warn, 2 disarm"),
        ParamDef("ORIGIN_LAT", 47.0, -90.0, 90.0, units="deg", description="geodetic origin of local NED"),
        ParamDef("ORIGIN_LON", 8.0, -180.0, 180.0, units="deg", description="geodetic origin of local NED"),
        ParamDef("ORIGIN_ALT_M", 0.0, -11000.0, 9000.0, units="m", description="origin altitude AMSL"),
        ParamDef(
            "WP_RADIUS_M",
            acceptance_radius_m,
            0.01,
            100.0,
            units="m",
            description="waypoint acceptance radius when the item gives 0",
        ),
        ParamDef(
            "PILOT_DEPTH_RATE",
            depth_rate_m_s,
            0.01,
            5.0,
            units="m/s",
            description="depth hold: target depth rate at full stick",
        ),
        ParamDef(
            "WP_SPD",
            0.0,
            0.0,
            10.0,
            units="m/s",
            description="GUIDED and AUTO speed over ground (0: as fast as the controller goes)",
        ),
        ParamDef(
            "PILOT_SPEED",
            100.0,
            10.0,
            500.0,
            units="cm/s",
            description="POSHOLD: speed of the held position at full stick (ArduSub's name and unit)",
        ),
        ParamDef("CIRCLE_RADIUS", 10.0, 0.0, 1000.0, units="m", description="CIRCLE mode radius"),
        ParamDef("CIRCLE_RATE", 3.0, -90.0, 90.0, units="deg/s", description="CIRCLE rate (> 0 clockwise)"),
        *(p.definition(limits) for p in LIMIT_PARAMS),
        *(
            ParamDef(
                f"SR0_{group}",
                hz,
                0,
                STREAM_RATE_MAX_HZ,
                True,
                units="Hz",
                description=f"stream rate of the {group} group to every ground station (0: off)",
            )
            for group, hz in STREAM_RATE_DEFAULTS_HZ.items()
        ),
        *button_params(),
        ParamDef(  # after the buttons: the parameters before keep their index
            "SFC_NOBARO_THST",
            10.0,
            -100.0,
            100.0,
            units="%",
            description="SURFACE without depth: thrust up, of the full (ArduSub's; < 0 down)",
        ),
        ParamDef(
            "ARMING_SKIPCHK",
            0,
            0,
            2**20 - 1,
            True,
            description="pre-arm checks to skip (ArduPilot's bits; bit 1 Barometer: the depth sensor's)",
        ),
    ]


def button_params() -> list[ParamDef]:
    """ArduSub's BTNn_FUNCTION and BTNn_SFUNCTION of the joystick's buttons, AP_JSButton's values only, with
    ArduSub's defaults (gcs_link/buttons.py)."""
    values = tuple(buttons.FUNCTIONS)
    return [
        ParamDef(
            f"BTN{n}_{kind}",
            default,
            min(values),
            max(values),
            True,
            description=f"joystick button {n}{shifted}: AP_JSButton's function number",
            values=values,
        )
        for n, pair in enumerate(buttons.DEFAULTS)
        for kind, shifted, default in zip(("FUNCTION", "SFUNCTION"), ("", " with shift"), pair, strict=True)
    ]


class Params:
    """Values of a fixed list of parameters, validated on every change and saved to `path` when given."""

    def __init__(self, defs: list[ParamDef], path: Path | None = None):
        for d in defs:
            if len(d.name) > NAME_MAX_CHARS:
                raise ValueError(f"parameter name {d.name!r} longer than {NAME_MAX_CHARS}")
        self.defs = list(defs)
        self._index = {d.name: i for i, d in enumerate(self.defs)}
        self._values = [float(d.default) for d in self.defs]
        self.path = Path(path) if path is not None else None

    def __len__(self) -> int:
        return len(self.defs)

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def index(self, name: str) -> int:
        """Index of `name` (KeyError when unknown)."""
        return self._index[name]

    def value(self, name: str) -> float:
        return self._values[self._index[name]]

    def by_index(self, index: int) -> tuple[ParamDef, float]:
        return self.defs[index], self._values[index]

    def check(self, name: str, value) -> str:
        """Why `value` may not be stored in `name` ("" when it may)."""
        if name not in self._index:
            return f"unknown parameter {name}"
        d = self.defs[self._index[name]]
        try:
            v = float(value)
        except (TypeError, ValueError):
            return f"{name}: not a number"
        if not math.isfinite(v):
            return f"{name}: not finite"
        if not d.min <= v <= d.max:
            return f"{name}: out of range {d.min:g}..{d.max:g}"
        if d.integer and v != round(v):
            return f"{name}: must be a whole number"
        if d.values and v not in d.values:
            return f"{name}: {v:g} is not one of its values"
        return ""

    def set(self, name: str, value) -> str:
        """Store `value` after `check`; returns the refusal ("" when stored). Saves when a path is set."""
        reason = self.check(name, value)
        if reason:
            return reason
        self._values[self._index[name]] = float(value)
        if self.path is not None:
            self.save(self.path)
        return ""

    def save(self, path: Path) -> None:
        """Write every value to `path` atomically (a crash never leaves half a file)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        lines = ["# Tidehold parameters (NAME VALUE)"]
        lines += [f"{d.name} {v!r}" for d, v in zip(self.defs, self._values, strict=True)]
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text("\n".join(lines) + "\n")
        os.replace(tmp, path)

    def load(self, path: Path) -> list[str]:
        """Read values saved by `save` (a missing file is no error); returns a warning per line refused.
        ValueError when the file cannot be read (a directory, binary)."""
        path = Path(path)
        if not path.exists():
            return []
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as error:
            raise ValueError(f"parameter file {path}: unreadable ({error.__class__.__name__})") from error
        warnings = []
        for n, line in enumerate(text.splitlines(), 1):
            words = line.split("#", 1)[0].replace(",", " ").split()
            if not words:
                continue
            if len(words) != 2:
                warnings.append(f"{path.name}:{n}: expected NAME VALUE")
                continue
            reason = self.check(*words)
            if reason:
                warnings.append(f"{path.name}:{n}: {reason}")
            else:
                self._values[self._index[words[0]]] = float(words[1])
        return warnings

    def control_settings(self, base: ControlSettings) -> ControlSettings:
        """`base` with the tuning parameters' values."""
        return dataclasses.replace(base, **fields_from(SETTINGS_PARAMS, self.value))

    def controller(self) -> str:
        return CONTROLLERS[int(self.value("CTRL_TYPE"))]

    def limits(self, home_ned_m=(0.0, 0.0, 0.0), zones=()) -> Limits:
        """The vehicle's limits as the parameters set them, with the fence's `zones` (uploaded, not
        parameters)."""
        fields = fields_from(LIMIT_PARAMS, self.value)
        return Limits(**fields, home_ned_m=tuple(home_ned_m), zones=tuple(zones))

    def thrust_limits_n(self) -> tuple[float | None, float | None]:
        """(reverse, forward) thruster limits [N], None where the preset's own apply."""
        lo, hi = self.value("THR_MIN_N"), self.value("THR_MAX_N")
        return (lo or None), (hi or None)


def apply_params(params: Params, core, names: list[str] | None = None) -> str:
    """Make `core` follow the parameters `names` (all when None); returns the core's refusal ("" when done).

    Tuning goes through `core.set_settings` and the controller through `core.set_controller` (both bumpless);
    restart-only and link-side parameters (failsafe timeouts, origin) are read where they are used.
    """
    names = [d.name for d in params.defs] if names is None else names
    if {p.name for p in SETTINGS_PARAMS} & set(names):
        settings = params.control_settings(core.settings)
        if settings != core.settings:
            result = core.set_settings(settings)
            if not result.ok:
                return result.reason
    if "CTRL_TYPE" in names and params.controller() != core.controller_name:
        result = core.set_controller(params.controller())
        if not result.ok:
            return result.reason
    if "CTRL_BLEND_S" in names:
        core.blend_s = params.value("CTRL_BLEND_S")
    if "WP_RADIUS_M" in names:
        core.default_acceptance_radius_m = params.value("WP_RADIUS_M")
    if "PILOT_DEPTH_RATE" in names:
        core.depth_rate_m_s = params.value("PILOT_DEPTH_RATE")
    if {p.name for p in LIMIT_PARAMS} & set(names):
        limits = params.limits(core.limits.home_ned_m, core.limits.zones)
        if limits.max_depth_m < limits.surface_depth_m:
            return "FENCE_ALT_MIN: above SURFACE_DEPTH"
        core.limits = limits
    if "WP_SPD" in names:
        core.speed_m_s = params.value("WP_SPD") or math.inf
    if "PILOT_SPEED" in names:
        core.pilot_speed_m_s = params.value("PILOT_SPEED") / 100.0
    if "CIRCLE_RADIUS" in names:
        core.circle_radius_m = params.value("CIRCLE_RADIUS")
    if "CIRCLE_RATE" in names:
        core.circle_rate_rad_s = math.radians(params.value("CIRCLE_RATE"))
    if "SFC_NOBARO_THST" in names:
        core.surface_nobaro_thrust_pct = params.value("SFC_NOBARO_THST")
    if "ARMING_SKIPCHK" in names:
        core.skip_depth_check = bool(int(params.value("ARMING_SKIPCHK")) & SKIP_BAROMETER_CHECK)
    return ""


def params_for_core(core, path: Path | None = None) -> tuple[Params, list[str]]:
    """The registry for `core` (defaults: its current tuning), with `path`'s saved values loaded and applied.

    Returns the registry (saving to `path` on every change) and the warnings of values refused on loading.
    """
    defs = definitions(
        core.settings,
        core.controller_name,
        core.default_acceptance_radius_m,
        core.depth_rate_m_s,
        core.blend_s,
        core.limits,
    )
    params = Params(defs)
    warnings = params.load(path) if path is not None else []
    reason = apply_params(params, core)
    if reason:
        warnings.append(f"saved tuning refused ({reason}): defaults kept")
        params = Params(defs)
        apply_params(params, core)
    params.path = Path(path) if path is not None else None
    return params, warnings
