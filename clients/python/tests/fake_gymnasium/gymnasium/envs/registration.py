"""gymnasium.envs.registration: EnvSpec and the registry."""
from dataclasses import dataclass, field


@dataclass
class EnvSpec:
    id: str
    entry_point: str = None
    vector_entry_point: str = None
    kwargs: dict = field(default_factory=dict)
    nondeterministic: bool = False


registry = {}
