"""Typed, validated environment configuration (the protocol's EnvConfig, field by field).

Every field defaults to None, meaning "the server's default" (listed in `DEFAULTS` and in the
README, with units); a value set here is sent to the server. Values are checked here before
anything is sent: an unknown key is a ValueError naming it and the allowed keys, a wrong type or
a non-finite number a TypeError / ValueError naming the value. The server checks ranges again
(InvalidArgument names the offending value).

    cfg = EnvConfig(max_strides=200, reward=RewardWeights(failure=10.0),
                    randomization=Randomization(phi=(0.04, 0.06)))
    cfg = EnvConfig.from_dict({"max_strides": 200, "reward": {"failure": 10.0}})
"""
import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Optional, Tuple

from ._proto import pb

GAITS = ("wheel", "normal")
CONTROLLERS = ("baseline", "none")
EARLY_CONTACT = ("impact", "fail")
LIFT_OFF = ("fail", "ignore")
PATHS = ("auto", "full", "zero_dynamics")
STEPPERS = ("auto", "dop853", "dopri5", "taylor")
INFO_DETAILS = ("full", "events")
ACTION_MODES = ("stride", "tick")
AUTORESET_MODES = ("next_step", "same_step", "disabled")


@dataclass
class Parameters:
    """Model and baseline controller (Table I; Table II's φ, α, T_set). Units kg, m, m/s², rad."""

    m_H: Optional[float] = None  #: hip mass [kg], default 1.0
    m_L: Optional[float] = None  #: leg mass [kg], default 0.5
    a: Optional[float] = None  #: leg tip to leg mass [m], default 0.5
    b: Optional[float] = None  #: leg mass to hip [m], default 0.5
    g: Optional[float] = None  #: gravity [m/s²], default 9.81
    phi: Optional[float] = None  #: slope [rad], default 0.05
    k_p: Optional[float] = None  #: proportional gain [1/s²], Eq. (15), default 2500
    k_d: Optional[float] = None  #: derivative gain [1/s], Eq. (15), default 100
    alpha: Optional[float] = None  #: hip angle at impact [rad] in (0, π), default 0.5
    T_set: Optional[float] = None  #: settling time [s], Eq. (16), default 1.12842
    gait: Optional[str] = None  #: "wheel" (default) or "normal"
    controller: Optional[str] = None  #: "baseline" (default) or "none"


@dataclass
class Simulation:
    """Integration and event options of the environment."""

    rtol: Optional[float] = None  #: relative tolerance, default 1e-8
    atol: Optional[float] = None  #: absolute tolerance, default 1e-8
    h_max: Optional[float] = None  #: largest step [s], default 0.05
    t_max: Optional[float] = None  #: stride timeout [s], default 10
    early_contact: Optional[str] = None  #: "impact" (default) or "fail"
    lift_off: Optional[str] = None  #: "fail" (default) or "ignore"
    mu: Optional[float] = None  #: friction coefficient of the slip check; 0 (default) disables
    #: "auto" (default: zero dynamics until a residual torque), "full" or "zero_dynamics"
    path: Optional[str] = None
    #: the full model's stepper: "auto" (default: "taylor" under the baseline controller, else
    #: "dop853"), "dop853", "dopri5" or "taylor"
    stepper: Optional[str] = None


@dataclass
class RewardWeights:
    """Weights of the reward terms (README: "Reward")."""

    survival: Optional[float] = None  #: stride mode, per valid stride, default 1
    velocity_change: Optional[float] = None  #: stride mode, per rad/s of |Δθ̇1⁺|, default 1
    progress: Optional[float] = None  #: tick mode, per metre of hip advance, default 1
    torque: Optional[float] = None  #: tick mode, per (N·m)²·s of residual, default 0.001
    stride: Optional[float] = None  #: tick mode, per completed stride, default 1
    failure: Optional[float] = None  #: both modes, subtracted on a failure, default 0


@dataclass
class StartNoise:
    """Uniform noise in [-w, w] [rad/s] on the Eq. (20) start at reset; 0 (default): none."""

    dtheta_minus: Optional[float] = None  #: added to θ̇⁻ (both legs)
    dtheta: Optional[float] = None  #: added to each pre-impact rate independently


@dataclass
class Randomization:
    """Domain randomization: (low, high) ranges sampled uniformly at every reset; None: fixed."""

    phi: Optional[Tuple[float, float]] = None  #: slope [rad]
    m_H: Optional[Tuple[float, float]] = None  #: hip mass [kg]
    m_L: Optional[Tuple[float, float]] = None  #: leg mass [kg]
    a: Optional[Tuple[float, float]] = None  #: [m]
    b: Optional[Tuple[float, float]] = None  #: [m]


@dataclass
class EnvConfig:
    """wheelgait::EnvConfig. The action mode and autoreset mode are arguments of the env classes."""

    parameters: Parameters = field(default_factory=Parameters)
    simulation: Simulation = field(default_factory=Simulation)
    stride_action_alpha: Optional[bool] = None  #: stride mode: action [T_set, alpha]; default False
    T_set_bounds: Optional[Tuple[float, float]] = None  #: stride action bounds [s], (0.5, 2)
    alpha_bounds: Optional[Tuple[float, float]] = None  #: [rad], default (0.2, 1.2)
    dt: Optional[float] = None  #: tick mode control period [s] in [1e-4, 0.1], default 0.01
    u_max: Optional[float] = None  #: tick mode residual bound [N·m], default 5
    dtheta_minus: Optional[float] = None  #: θ̇⁻ of the Eq. (20) start [rad/s], default 1.5
    start_noise: StartNoise = field(default_factory=StartNoise)
    max_strides: Optional[int] = None  #: truncate after this many strides; 0: never; default 100
    max_seconds: Optional[float] = None  #: truncate at this episode time [s]; 0: never (default)
    max_rate: Optional[float] = None  #: observation bound on |θ̇1|, |θ̇2| [rad/s], default 50
    reward: RewardWeights = field(default_factory=RewardWeights)
    randomization: Randomization = field(default_factory=Randomization)

    @classmethod
    def from_dict(cls, values):
        """An EnvConfig from a (nested) dict; unknown keys are a ValueError naming the allowed."""
        return _from_dict(cls, values, "")

    def to_dict(self):
        """The fields that are set, as a nested dict (None and empty sub-configs left out)."""
        return _to_dict(self)

    def validate(self):
        """Checks types and finiteness of every set field; raises TypeError / ValueError."""
        _validate(self, "")
        _check_u_max(self)
        return self

    def to_proto(self):
        """The protocol message (validated first)."""
        self.validate()
        message = pb.EnvConfig()
        _fill(message, self)
        return message

    def replace(self, **changes):
        """A copy with top-level fields changed (validated like the constructor's keywords)."""
        return _from_dict(EnvConfig, _merge(self.to_dict(), changes), "")


#: The server's default of every key (wheelgait::EnvConfig), as a nested dict.
DEFAULTS = {
    "parameters": {"m_H": 1.0, "m_L": 0.5, "a": 0.5, "b": 0.5, "g": 9.81, "phi": 0.05,
                   "k_p": 2500.0, "k_d": 100.0, "alpha": 0.5, "T_set": 1.12842,
                   "gait": "wheel", "controller": "baseline"},
    "simulation": {"rtol": 1e-8, "atol": 1e-8, "h_max": 0.05, "t_max": 10.0,
                   "early_contact": "impact", "lift_off": "fail", "mu": 0.0, "path": "auto",
                   "stepper": "auto"},
    "stride_action_alpha": False, "T_set_bounds": (0.5, 2.0), "alpha_bounds": (0.2, 1.2),
    "dt": 0.01, "u_max": 5.0, "dtheta_minus": 1.5,
    "start_noise": {"dtheta_minus": 0.0, "dtheta": 0.0},
    "max_strides": 100, "max_seconds": 0.0, "max_rate": 50.0,
    "reward": {"survival": 1.0, "velocity_change": 1.0, "progress": 1.0, "torque": 0.001,
               "stride": 1.0, "failure": 0.0},
    "randomization": {"phi": None, "m_H": None, "m_L": None, "a": None, "b": None},
}

_ENUMS = {
    ("parameters", "gait"): ("Gait", "GAIT_", GAITS),
    ("parameters", "controller"): ("ControllerKind", "CONTROLLER_KIND_", CONTROLLERS),
    ("simulation", "early_contact"): ("EarlyContactPolicy", "EARLY_CONTACT_POLICY_", EARLY_CONTACT),
    ("simulation", "lift_off"): ("LiftOffPolicy", "LIFT_OFF_POLICY_", LIFT_OFF),
    ("simulation", "path"): ("IntegrationPath", "INTEGRATION_PATH_", PATHS),
    ("simulation", "stepper"): ("Stepper", "STEPPER_", STEPPERS),
}
_RANGES = {"T_set_bounds", "alpha_bounds"}


def allowed_keys(cls=EnvConfig):
    return [f.name for f in dataclasses.fields(cls)]


def _from_dict(cls, values, prefix):
    if isinstance(values, cls):
        return values
    if not isinstance(values, dict):
        raise TypeError("config%s must be a dict or %s, got %r" %
                        (" key '%s'" % prefix[:-1] if prefix else "", cls.__name__, values))
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in values.items():
        if key not in fields:
            raise ValueError("unknown config key '%s%s'; allowed: %s" %
                             (prefix, key, ", ".join(prefix + k for k in fields)))
        sub = _SUBCONFIGS.get(fields[key].name) if cls is EnvConfig else None
        kwargs[key] = _from_dict(sub, value, prefix + key + ".") if sub else value
    result = cls(**kwargs)
    _validate(result, prefix)
    return result


def _merge(base, changes):
    out = dict(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        elif dataclasses.is_dataclass(value):
            out[key] = _to_dict(value)
        else:
            out[key] = value
    return out


def _to_dict(obj):
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            value = _to_dict(value)
            if value:
                out[f.name] = value
        elif value is not None:
            out[f.name] = value
    return out


U_MAX_FACTOR = 10.0


def u_max_limit(config):
    """The largest u_max accepted [N·m]: U_MAX_FACTOR x (m_H + 2 m_L) g (a + b), ten times the
    torque of the whole robot's weight at leg length (19.6 N·m with the defaults, so 196).

    Why: the hip torque acts between the legs, and its reaction on the stance leg is carried by
    the ground at the tip, which can only push. A residual torque of the order of the weight's
    torque at leg length already lifts the stance tip off within a tick (an episode ending in
    OUTCOME_LIFT_OFF), so a wider box holds no walking, only actions a learner wastes samples
    on, and a unit-scaled action ([-1, 1] onto [-u_max, u_max]) loses its resolution."""
    p = config.parameters
    d = DEFAULTS["parameters"]
    m_H, m_L, a, b, g = (getattr(p, k) if getattr(p, k) is not None else d[k]
                         for k in ("m_H", "m_L", "a", "b", "g"))
    return U_MAX_FACTOR * (m_H + 2 * m_L) * g * (a + b)


def _check_u_max(config):
    if config.u_max is None:
        return
    limit = u_max_limit(config)
    if not 0 < config.u_max <= limit:
        raise ValueError("config key 'u_max' = %r N·m: must be in (0, %.4g] (10 x (m_H + 2 m_L) "
                         "g (a + b); a larger residual torque lifts the stance tip off at "
                         "once, see wheelgait.config.u_max_limit)" % (config.u_max, limit))


def _check_number(name, value, integer=False):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError("config key '%s' must be a number, got %r" % (name, value))
    if integer and not float(value).is_integer():
        raise TypeError("config key '%s' must be an integer, got %r" % (name, value))
    if not math.isfinite(float(value)):
        raise ValueError("config key '%s' must be finite, got %r" % (name, value))


def _check_range(name, value):
    try:
        low, high = value
    except (TypeError, ValueError):
        raise TypeError("config key '%s' must be a (low, high) pair, got %r" % (name, value))
    _check_number(name + "[0]", low)
    _check_number(name + "[1]", high)
    if low > high:
        raise ValueError("config key '%s' = %r: low > high" % (name, value))


def _validate(obj, prefix):
    for f in dataclasses.fields(obj):
        name = prefix + f.name
        value = getattr(obj, f.name)
        sub = _SUBCONFIGS.get(f.name) if isinstance(obj, EnvConfig) else None
        if sub is not None:
            if not isinstance(value, sub):
                raise TypeError("config key '%s' must be a %s or a dict, got %r" %
                                (name, sub.__name__, value))
            _validate(value, name + ".")
            continue
        if value is None:
            continue
        enum = _ENUMS.get((prefix[:-1], f.name))
        if enum is not None:
            if value not in enum[2]:
                raise ValueError("config key '%s' = %r; allowed: %s" %
                                 (name, value, ", ".join(enum[2])))
        elif f.name in _RANGES or isinstance(obj, Randomization):
            _check_range(name, value)
        elif f.name == "stride_action_alpha":
            if not isinstance(value, bool):
                raise TypeError("config key '%s' must be a bool, got %r" % (name, value))
        else:
            _check_number(name, value, integer=(f.name == "max_strides"))


_SUBCONFIGS = {"parameters": Parameters, "simulation": Simulation, "start_noise": StartNoise,
               "reward": RewardWeights, "randomization": Randomization}


def _fill(message, obj, prefix=""):
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            _fill(getattr(message, f.name), value, f.name)
        elif value is None:
            continue
        elif (prefix, f.name) in _ENUMS:
            enum_name, enum_prefix, _ = _ENUMS[(prefix, f.name)]
            setattr(message, f.name, getattr(pb, enum_name).Value(enum_prefix + value.upper()))
        elif f.name in _RANGES or isinstance(obj, Randomization):
            getattr(message, f.name).low = float(value[0])
            getattr(message, f.name).high = float(value[1])
        elif f.name == "max_strides":
            setattr(message, f.name, int(value))
        elif f.name == "stride_action_alpha":
            setattr(message, f.name, bool(value))
        else:
            setattr(message, f.name, float(value))


def make_config(config=None, **keys):
    """An EnvConfig from `config` (None, a dict or an EnvConfig) with top-level `keys` merged in."""
    if config is None:
        base = EnvConfig()
    elif isinstance(config, EnvConfig):
        base = config
    elif isinstance(config, dict):
        base = EnvConfig.from_dict(config)
    else:
        raise TypeError("config must be None, a dict or a wheelgait.EnvConfig, got %r" % (config,))
    base.validate()
    return base.replace(**keys).validate() if keys else base


def from_proto(message):
    """A resolved EnvConfig (every field set) from the protocol message the server echoes."""
    def read(msg, cls, prefix):
        kwargs = {}
        for f in dataclasses.fields(cls):
            if prefix == "" and f.name in _SUBCONFIGS:
                kwargs[f.name] = read(getattr(msg, f.name), _SUBCONFIGS[f.name], f.name)
                continue
            if (prefix, f.name) in _ENUMS:
                enum_name, enum_prefix, allowed = _ENUMS[(prefix, f.name)]
                number = getattr(msg, f.name)
                text = getattr(pb, enum_name).Name(number)[len(enum_prefix):].lower()
                kwargs[f.name] = text if text in allowed else DEFAULTS[prefix][f.name]
            elif f.name in _RANGES or cls is Randomization:
                if msg.HasField(f.name):
                    r = getattr(msg, f.name)
                    kwargs[f.name] = (r.low, r.high)
            elif f.name == "stride_action_alpha":
                kwargs[f.name] = bool(msg.stride_action_alpha)
            elif msg.HasField(f.name):
                kwargs[f.name] = getattr(msg, f.name)
        return cls(**kwargs)
    return read(message, EnvConfig, "")
