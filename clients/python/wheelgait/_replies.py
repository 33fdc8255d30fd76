"""Decoded replies -> what the environments return: Info columns by name, arrays shaped per
sub-environment. The general code, for any reply _decode.decode read;
_layout.py does the same for step replies of a remembered layout, and is tested against this.
"""
import numpy as np

from ._proto import pb

_OUTCOMES = np.array([v.name[len("OUTCOME_"):].lower()
                      for v in sorted(pb.Outcome.DESCRIPTOR.values, key=lambda v: v.number)])
_OUTCOME_NUMBERS = sorted(v.number for v in pb.Outcome.DESCRIPTOR.values)
assert _OUTCOME_NUMBERS == list(range(len(_OUTCOME_NUMBERS))), "Outcome numbers are not dense"

# Info flag bits (Info.flags): name -> bit.
FLAG_BITS = {"stride_ended": 1, "early_contact": 2, "out_of_bounds": 4, "reset": 8}
# Info.episode_parameters, per sub-environment.
EPISODE_PARAMETERS = ("phi", "m_H", "m_L", "a", "b")
# Info.episode_* -> the keys of Gymnasium's RecordEpisodeStatistics info["episode"].
EPISODE_STATISTICS = {"episode_return": "r", "episode_length": "l", "episode_time": "t"}

# Row v: the bits of the byte v, least significant first (np.unpackbits, bitorder "little").
BITS = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1,
                     bitorder="little").view(np.bool_)


def aligned(array):
    """The learner-facing arrays (observations, rewards) aligned, as numpy and torch like."""
    return array if array.flags.aligned else array.copy()


def outcome_names(values):
    """Outcome enum values -> names ("impact", "lift_off", ...), vectorized."""
    values = np.asarray(values)
    if values.dtype == np.int32:  # as decoded: one look at the range (negatives are >= 2^31)
        if not values.size or values.view(np.uint32).max() < len(_OUTCOMES):
            return _OUTCOMES.take(values)
    values = np.asarray(values, dtype=np.int64)
    if values.size and (values.min() < 0 or values.max() >= len(_OUTCOMES)):
        bad = values[(values < 0) | (values >= len(_OUTCOMES))][0]
        raise ValueError("unknown Outcome value %d from the server" % bad)
    return _OUTCOMES[values]


def decode_info(info, num_envs):
    """An Info message (as decoded by _wire) -> dict of arrays, num_envs entries each."""
    out = {}
    for name, values in info.items():
        if name == "outcome":
            out["outcome"] = outcome_names(values)
        elif name == "flags":
            bits = BITS.take(values.astype(np.uint8), axis=0)  # (num_envs, 8) bools
            for flag, bit in FLAG_BITS.items():
                out[flag] = bits[:, bit.bit_length() - 1]
        elif isinstance(values, np.ndarray):
            if len(values) == num_envs:
                out[name] = values
            elif len(values) and len(values) % num_envs == 0:
                out[name] = values.reshape(num_envs, -1)
        elif isinstance(values, dict):
            sub = decode_info(values, num_envs)
            if sub:
                out[name] = sub
    parameters = out.pop("episode_parameters", None)
    if parameters is not None and parameters.ndim == 2:
        out["parameters"] = {k: parameters[:, j] for j, k in enumerate(EPISODE_PARAMETERS)}
    if "episode_return" in out:
        out["episode"] = {short: out.pop(name) for name, short in EPISODE_STATISTICS.items()
                          if name in out}
    return out


def finish_step(reply, num_envs, obs_dim, same_step, keep_parameters):
    """A decoded StepResponse -> the step's reply, in place: observations (num_envs, obs_dim),
    the infos decoded, info["ticks"]; keep_parameters(info) before the same-step final info is
    made (a copy of the info when nothing ended)."""
    n = num_envs
    reply["observation"] = aligned(reply["observation"]).reshape(n, obs_dim)
    reply["reward"] = aligned(reply["reward"])
    reply["info"] = decode_info(reply.get("info", {}), n)
    if len(reply.get("ticks", ())) == n:
        reply["info"]["ticks"] = reply["ticks"]
    keep_parameters(reply["info"])
    if same_step:
        if len(reply.get("final_observation", ())):
            reply["final_observation"] = aligned(reply["final_observation"]).reshape(n, obs_dim)
            reply["final_info"] = decode_info(reply.get("final_info", {}), n)
        else:  # nothing ended: the same layout, masked out by autoreset
            reply["final_observation"] = np.zeros((n, obs_dim))
            reply["final_info"] = dict(reply["info"])
    return reply
