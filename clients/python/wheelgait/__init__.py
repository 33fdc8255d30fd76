"""wheelgait: the wheel-gait compass biped of Sedoguchi and Asano as a Gymnasium 1.x environment,
served by wheelgait-server (C++) over ZeroMQ.

Public API (stable; the README's "Python package" section documents every key):

    WheelGaitEnv(endpoint=None, action_mode="stride" | "tick", *,
                 config=None, render_mode=None | "rgb_array", info_detail="full" | "events",
                 timeout=5.0, request_timeout=300.0, heartbeat_interval=None, curve=None,
                 resume=False, checkpoint_interval=32, **config_keys)
        .reset(*, seed=None, options=None) -> (obs, info)
        .step(action) -> (obs, reward, terminated, truncated, info)
        .render() -> uint8 (H, W, 3) | None;  .close();  with-statement
        .observation_space, .action_space, .observation_names, .action_names, .spec,
        .np_random, .metadata, .render_mode, .config, .get_state(), .set_state(blob)

    WheelGaitVectorEnv(num_envs, endpoint=None, action_mode="stride",
                       autoreset_mode="next_step" | "same_step" | "disabled", *,
                       endpoints=None, ...the same keywords...)
        .reset(*, seed=None | int | list, options=None) -> (obs (N, d), infos)
        .step(actions (N, act_dim)) -> (obs, rewards, terminations, truncations, infos)
        .single_observation_space, .observation_space (batched), .single_action_space,
        .action_space, .metadata["autoreset_mode"] (AutoresetMode), .render() -> tuple

    EnvConfig, Parameters, Simulation, RewardWeights, StartNoise, Randomization  (wheelgait.config)
    AutoresetMode             gymnasium.vector.AutoresetMode, or the same enum without gymnasium
    endpoint None: $WHEELGAIT_ENDPOINT, else the process's embedded wheelgait-server (started at
    first use on a private ipc endpoint, stopped at exit; see wheelgait.embedded)
    serve(endpoint=None, *, args=())   a wheelgait-server of your own, as a context manager
    Client                    one session with a server (low level)
    analysis.fixed_point / multipliers / sweep   the return-map analysis as numpy arrays
    errors: WheelgaitError > ServerError > InvalidArgument (ValueError), NotFound,
            ResourceExhausted, FailedPrecondition, SessionLost; ServerUnavailable
            (ConnectionError), ServerTimeout (TimeoutError), EnvClosed, ProtocolError

With gymnasium importable the environments subclass gymnasium.Env / gymnasium.vector.VectorEnv
and `import wheelgait` registers "WheelGait-v0" (stride mode) and "WheelGaitTick-v0" (tick mode):
gymnasium.make("WheelGait-v0", endpoint=...), gymnasium.make_vec("WheelGaitTick-v0", 16, ...).
"""
from . import analysis, embedded
from ._gym import HAVE_GYMNASIUM, AutoresetMode, register_envs
from .client import Client
from .config import (DEFAULTS, EnvConfig, Parameters, Randomization, RewardWeights, Simulation,
                     StartNoise)
from .embedded import serve
from .env import WheelGaitEnv
from .errors import (EnvClosed, FailedPrecondition, InvalidArgument, NotFound, ProtocolError,
                     ResourceExhausted, ServerError, ServerTimeout, ServerUnavailable,
                     SessionLost, WheelgaitError)
from .vector_env import WheelGaitVectorEnv

__version__ = "1.1.0"

ENV_IDS = register_envs()

__all__ = [
    "WheelGaitEnv", "WheelGaitVectorEnv", "Client", "AutoresetMode", "analysis", "serve",
    "EnvConfig", "Parameters", "Simulation", "RewardWeights", "StartNoise", "Randomization",
    "DEFAULTS", "HAVE_GYMNASIUM", "ENV_IDS",
    "WheelgaitError", "ServerError", "InvalidArgument", "NotFound", "ResourceExhausted",
    "FailedPrecondition", "SessionLost", "ServerUnavailable", "ServerTimeout", "EnvClosed",
    "ProtocolError",
]
