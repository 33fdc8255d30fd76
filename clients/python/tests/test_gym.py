"""The gymnasium path (subclassing, registration, AutoresetMode) with a stand-in gymnasium on
sys.path, in a subprocess; and the path without gymnasium, in this process."""
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import wheelgait
from wheelgait import _gym

HERE = pathlib.Path(__file__).resolve().parent
SOURCE = HERE.parent

SCRIPT = r"""
import sys
import numpy as np
import gymnasium
import wheelgait
from gymnasium.envs.registration import registry

assert wheelgait.HAVE_GYMNASIUM and wheelgait.ENV_IDS == ["WheelGait-v0", "WheelGaitTick-v0"]
assert issubclass(wheelgait.WheelGaitEnv, gymnasium.Env)
assert issubclass(wheelgait.WheelGaitVectorEnv, gymnasium.vector.VectorEnv)
assert wheelgait.AutoresetMode is gymnasium.vector.AutoresetMode
for env_id, mode in (("WheelGait-v0", "stride"), ("WheelGaitTick-v0", "tick")):
    spec = registry[env_id]
    assert spec.entry_point == "wheelgait.env:WheelGaitEnv", spec
    assert spec.vector_entry_point == "wheelgait.vector_env:WheelGaitVectorEnv", spec
    assert spec.kwargs == {"action_mode": mode}, spec
env = gymnasium.make("WheelGaitTick-v0", endpoint=sys.argv[1], max_seconds=0.03)
assert env.spec is registry["WheelGaitTick-v0"]
assert isinstance(env.observation_space, gymnasium.spaces.Box)
obs, info = env.reset(seed=3)
assert obs in env.observation_space and obs.shape == (5,)
assert env.np_random.bit_generator.state == np.random.Generator(
    np.random.PCG64(np.random.SeedSequence(3))).bit_generator.state
truncated = [env.step([0.0])[3] for _ in range(3)]
assert truncated == [False, False, True], truncated
env.close()
direct = wheelgait.WheelGaitEnv(sys.argv[1], "stride")
assert type(direct.spec).__module__ == "gymnasium.envs.registration"
assert direct.spec.id == "WheelGait-v0"
direct.close()
envs = gymnasium.make_vec("WheelGait-v0", 2, endpoint=sys.argv[1],
                          autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP)
assert envs.metadata["autoreset_mode"] is gymnasium.vector.AutoresetMode.SAME_STEP
assert isinstance(envs.action_space, gymnasium.spaces.Box) and envs.action_space.shape == (2, 1)
envs.reset(seed=0)
envs.close()
assert envs.closed
wheelgait.register_envs()  # idempotent
print("ok")
"""


def test_subclasses_and_registers_with_gymnasium(endpoint):
    env = dict(os.environ)
    paths = [str(HERE / "fake_gymnasium")]
    if not os.environ.get("WHEELGAIT_EXPECT_INSTALLED"):
        paths.append(str(SOURCE))
    env["PYTHONPATH"] = os.pathsep.join(paths + [env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, "-c", SCRIPT, endpoint], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_without_gymnasium_the_same_api_stands_alone(endpoint):
    assert not wheelgait.HAVE_GYMNASIUM  # gymnasium is not installable on this machine
    assert wheelgait.ENV_IDS == []
    assert [m.value for m in wheelgait.AutoresetMode] == ["NextStep", "SameStep", "Disabled"]
    with wheelgait.WheelGaitEnv(endpoint, "tick") as env:
        assert isinstance(env.spec, _gym.EnvSpec) and env.spec.id == "WheelGaitTick-v0"
        assert env.unwrapped is env
        env.reset(seed=11)
        assert env.np_random_seed == 11
        reference = np.random.Generator(np.random.PCG64(np.random.SeedSequence(11)))
        assert env.np_random.bit_generator.state == reference.bit_generator.state
        again = env.spec.make()
        assert again.action_mode == "tick" and again.endpoint == endpoint
        again.close()


def test_autoreset_mode_names():
    assert _gym.autoreset_mode("same_step") == (wheelgait.AutoresetMode.SAME_STEP, "same_step")
    assert _gym.autoreset_mode(wheelgait.AutoresetMode.DISABLED)[1] == "disabled"
    with pytest.raises(ValueError, match="allowed: next_step, same_step, disabled"):
        _gym.autoreset_mode("NextStep")
    with pytest.raises(ValueError, match="seed must be a non-negative int"):
        _gym._np_random(-3)
