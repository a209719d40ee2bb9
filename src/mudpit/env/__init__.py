"""MDP layer (Section 3.1): observation, action mapping and command filter, TICR reward, and the
functional (gymnax) and Gymnasium environments.

``MudPitEscape-v0`` is registered with Gymnasium by ``import mudpit`` (which importing this package
implies), so ``gymnasium.make("MudPitEscape-v0")`` works after either import.
"""

from mudpit.env.config import EnvConfig
from mudpit.env.functional import (
    ZONES,
    EnvParams,
    EnvState,
    MudPitEnv,
    make_params,
    reset_to,
    step_to,
)

__all__ = [
    "ZONES",
    "EnvConfig",
    "EnvParams",
    "EnvState",
    "MudPitEnv",
    "make_params",
    "reset_to",
    "step_to",
]
