"""What WheelGaitEnv and WheelGaitVectorEnv share: creation arguments, spaces, info layout."""
import numbers

import numpy as np

from ._gym import Box
from ._proto import pb
from .config import ACTION_MODES, INFO_DETAILS, make_config

DEFAULT_ENDPOINT = None  # the embedded server (wheelgait.embedded.default_endpoint)


def resolve_endpoint(endpoint):
    """None -> $WHEELGAIT_ENDPOINT or the process's embedded server; else as given."""
    if endpoint is None:
        from .embedded import default_endpoint

        return default_endpoint()
    return endpoint
RENDER_MODES = ["rgb_array"]


def remake(cls, kwargs):
    """What a pickled environment becomes: a new one made with the same arguments."""
    return cls(**kwargs)


def connection_options(timeout, request_timeout, heartbeat_interval, curve):
    return {"timeout": timeout, "request_timeout": request_timeout,
            "heartbeat_interval": heartbeat_interval, "curve": curve}


def check_action_mode(action_mode):
    if action_mode not in ACTION_MODES:
        raise ValueError("action_mode %r; allowed: %s" % (action_mode, ", ".join(ACTION_MODES)))
    return action_mode


def check_render_mode(render_mode):
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError("render_mode %r; allowed: None, %s" %
                         (render_mode, ", ".join(RENDER_MODES)))
    return render_mode


def create_request(num_envs, action_mode, autoreset_name, config, config_keys, info_detail):
    """(the validated EnvConfig, a pb.CreateRequest). Nothing is sent."""
    check_action_mode(action_mode)
    if info_detail not in INFO_DETAILS:
        raise ValueError("info_detail %r; allowed: %s" % (info_detail, ", ".join(INFO_DETAILS)))
    cfg = make_config(config, **config_keys)
    request = pb.CreateRequest(
        num_envs=num_envs,
        action_mode=pb.ActionMode.Value("ACTION_MODE_" + action_mode.upper()),
        autoreset_mode=pb.AutoresetMode.Value("AUTORESET_MODE_" + autoreset_name.upper()),
        info_detail=pb.InfoDetail.Value("INFO_DETAIL_" + info_detail.upper()))
    request.config.CopyFrom(cfg.to_proto())
    return cfg, request


def spec_box(spec):
    """A protocol Spec -> (Box of one sub-environment, names). Every array of this protocol is
    float64 (Spec.dtype); the shape is Spec.shape (flat when unset)."""
    if spec.dtype not in (pb.DTYPE_UNSPECIFIED, pb.DTYPE_FLOAT64):
        raise ValueError("spec %r has dtype %s; this client knows float64 only" %
                         (spec.name, pb.DType.Name(spec.dtype)))
    low = np.array(spec.lower, dtype=np.float64)
    high = np.array(spec.upper, dtype=np.float64)
    if len(spec.shape):
        low, high = low.reshape(tuple(spec.shape)), high.reshape(tuple(spec.shape))
    return Box(low, high, dtype=np.float64), list(spec.names)


def unit_scaled(box, unit_actions):
    """(the action Box offered, (low, half range) to map an offered action onto the physical
    one, or None). unit_actions: [-1, 1] per component, mapped linearly onto [low, high]."""
    if not unit_actions:
        return box, None
    low = np.asarray(box.low, dtype=np.float64)
    half = (np.asarray(box.high, dtype=np.float64) - low) / 2
    return Box(-np.ones_like(low), np.ones_like(low), dtype=np.float64), (low, half)


def physical(actions, scale):
    """Unit-scaled actions -> the physical ones (low + (x + 1) * half range)."""
    if scale is None:
        return actions
    low, half = scale
    return low + (actions + 1.0) * half


def check_ticks(ticks, action_mode):
    if isinstance(ticks, bool) or not isinstance(ticks, numbers.Integral) or ticks < 1:
        raise ValueError("ticks must be an int >= 1, got %r" % (ticks,))
    if ticks != 1 and action_mode != "tick":
        raise ValueError("ticks = %d: multi-tick steps are for action_mode='tick' only" % ticks)
    return int(ticks)


def resolved_config(created, requested):
    """The configuration in force (CreateResponse.config, every default filled in)."""
    from .config import from_proto

    return from_proto(created.config) if created.HasField("config") else requested


def batch_box(single, n):
    return Box(np.tile(single.low, (n, 1)), np.tile(single.high, (n, 1)), dtype=single.dtype)


def check_seed(seed, what="seed"):
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0 or \
            seed >= 1 << 64:
        raise ValueError("%s must be an int in [0, 2**64) or None, got %r" % (what, seed))
    return int(seed)


def check_options(options, allowed):
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise TypeError("options must be a dict or None, got %r" % (options,))
    for key in options:
        if key not in allowed:
            raise ValueError("unknown reset option %r; allowed: %s" % (key, ", ".join(allowed)))
    if options.get("dtheta_minus") is not None and options.get("post_impact") is not None:
        raise ValueError("reset options dtheta_minus and post_impact exclude each other")
    return options


def with_masks(info, mask, masks=None):
    """Gymnasium 1.x vector info: every key paired with a boolean `_key` mask (nested dicts get
    masks of their own); `masks` gives other masks for some keys. The masks are read-only
    arrays shared between keys (pass them read-only: frozen(mask))."""
    out = {}
    for key, value in info.items():
        own = mask if masks is None or key not in masks else masks[key]
        out[key] = with_masks(value, own) if isinstance(value, dict) else value
        out["_" + key] = own
    return out


def frozen(mask):
    """A read-only copy of a mask, to share between the `_key` entries of an info."""
    out = np.array(mask, dtype=bool)
    out.flags.writeable = False
    return out


# Info keys tick mode measures at the end of a step and stride mode does not (the server leaves
# them 0): left out of stride-mode infos, where fz_min and hip_work describe the stride.
TICK_ONLY_INFO = ("u", "fx", "fz")


def drop_unmeasured(info, action_mode):
    if action_mode == "stride":
        for key in TICK_ONLY_INFO:
            info.pop(key, None)
    return info


def select(info, index):
    """The info of sub-environment `index` as Python scalars (nested dicts kept)."""
    out = {}
    for key, value in info.items():
        if isinstance(value, dict):
            out[key] = select(value, index)
        else:
            item = value[index]
            out[key] = item.item() if isinstance(item, np.generic) else item
    return out
