"""EnvConfig: typed keys validated before sending, and the protocol message they make."""
import math

import pytest

from wheelgait import DEFAULTS, EnvConfig, RewardWeights
from wheelgait._proto import pb
from wheelgait.config import allowed_keys, from_proto, make_config


def test_keys_map_to_the_protocol_fields():
    cfg = EnvConfig.from_dict({
        "parameters": {"phi": 0.04, "gait": "normal", "controller": "none"},
        "simulation": {"rtol": 1e-8, "lift_off": "ignore"},
        "dt": 0.02, "max_strides": 200, "stride_action_alpha": True,
        "T_set_bounds": (0.8, 1.6), "reward": {"failure": 10}, "start_noise": {"dtheta": 0.1},
        "randomization": {"m_H": [0.9, 1.1]}})
    m = cfg.to_proto()
    assert m.parameters.phi == 0.04 and not m.parameters.HasField("m_H")
    assert m.parameters.gait == pb.GAIT_NORMAL
    assert m.parameters.controller == pb.CONTROLLER_KIND_NONE
    assert m.simulation.rtol == 1e-8 and m.simulation.lift_off == pb.LIFT_OFF_POLICY_IGNORE
    assert m.dt == 0.02 and m.max_strides == 200 and m.stride_action_alpha
    assert (m.T_set_bounds.low, m.T_set_bounds.high) == (0.8, 1.6)
    assert m.reward.failure == 10.0 and not m.reward.HasField("survival")
    assert m.start_noise.dtheta == 0.1
    assert (m.randomization.m_H.low, m.randomization.m_H.high) == (0.9, 1.1)
    assert not m.randomization.HasField("phi")
    back = from_proto(m)
    assert back.parameters.gait == "normal" and back.randomization.m_H == (0.9, 1.1)
    assert back.max_strides == 200 and back.parameters.m_H is None


def test_unset_keys_are_left_to_the_server():
    assert EnvConfig().to_proto().SerializeToString() == b""
    assert EnvConfig().to_dict() == {}
    assert DEFAULTS["max_strides"] == 100 and DEFAULTS["reward"]["torque"] == 0.001
    assert set(DEFAULTS) == set(allowed_keys())


def test_unknown_keys_name_themselves_and_the_allowed_ones():
    with pytest.raises(ValueError) as error:
        EnvConfig.from_dict({"max_stride": 3})
    assert str(error.value).startswith("unknown config key 'max_stride'; allowed: parameters, ")
    assert "max_strides" in str(error.value)
    with pytest.raises(ValueError, match=r"'simulation.tol'; allowed: simulation.rtol"):
        make_config({"simulation": {"tol": 1e-8}})
    with pytest.raises(ValueError, match="'reward.surviv'"):
        make_config(None, reward={"surviv": 1})


@pytest.mark.parametrize("values, error, text", [
    ({"dt": "0.01"}, TypeError, "'dt' must be a number"),
    ({"dt": math.nan}, ValueError, "'dt' must be finite"),
    ({"max_strides": 2.5}, TypeError, "'max_strides' must be an integer"),
    ({"stride_action_alpha": 1}, TypeError, "must be a bool"),
    ({"parameters": {"gait": "wheels"}}, ValueError, "'parameters.gait' = 'wheels'; allowed: "
                                                      "wheel, normal"),
    ({"T_set_bounds": (2.0, 1.0)}, ValueError, "low > high"),
    ({"randomization": {"phi": 0.05}}, TypeError, "(low, high) pair"),
    ({"reward": 3}, TypeError, "config key 'reward' must be a dict"),
    ({"u_max": True}, TypeError, "'u_max' must be a number"),
])
def test_bad_values_are_refused(values, error, text):
    with pytest.raises(error) as raised:
        EnvConfig.from_dict(values)
    assert text in str(raised.value)


def test_replace_and_dataclass_arguments():
    cfg = make_config({"max_strides": 5, "reward": {"failure": 1.0}}, dt=0.02,
                      reward={"stride": 2.0})
    assert cfg.max_strides == 5 and cfg.dt == 0.02
    assert cfg.reward == RewardWeights(failure=1.0, stride=2.0)
    cfg = make_config(EnvConfig(reward=RewardWeights(torque=0.5)))
    assert cfg.to_proto().reward.torque == 0.5
    with pytest.raises(TypeError, match="config must be None, a dict or a wheelgait.EnvConfig"):
        make_config([("dt", 0.01)])
