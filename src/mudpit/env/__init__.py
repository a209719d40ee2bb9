"""MDP layer (Section 3.1): observation, action mapping and command filter, TICR reward, and the
functional (gymnax) and Gymnasium environments.

Importing this package registers ``MudPitEscape-v0`` with Gymnasium (string entry points: the JAX
environment is built only when ``gymnasium.make`` asks for it), so ``import mudpit.env`` followed by
``gymnasium.make("MudPitEscape-v0")`` works, and so does ``gymnasium.make("mudpit.env:MudPitEscape-v0")``.
"""

from mudpit.env.gym import register_envs

register_envs()
