"""wheelgait: Gymnasium-style Python client for the wheel-gait biped server."""
from .client import Client
from .env import WheelGaitEnv, WheelGaitVectorEnv
from .errors import ServerUnavailable, WheelgaitError

__all__ = ["Client", "WheelGaitEnv", "WheelGaitVectorEnv", "WheelgaitError", "ServerUnavailable"]
