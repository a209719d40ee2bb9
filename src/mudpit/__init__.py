"""MudPit: an articulated road roller escaping slippery mud pits, in JAX.

Importing the package registers the Gymnasium environment ``MudPitEscape-v0`` and nothing heavier: the
entry points are strings, so JAX and the scenario bank are loaded only when ``gymnasium.make`` builds
the environment. ``gymnasium.make("mudpit:MudPitEscape-v0")`` imports the package itself, so it needs
no import at all. It also sets the XLA CPU flags the simulator runs best with (:data:`CPU_FLAGS`).
"""

import os

__version__ = "0.2.0"

#: The Gymnasium id of the escape task (single environment and ``gymnasium.make_vec``).
ENV_ID = "MudPitEscape-v0"

#: XLA's CPU flags the simulator runs best with, set when the package is imported (before JAX starts
#: its backend; a flag the user set already wins). ``ynn_fusion_type=dot`` hands XLA's YNNPACK library
#: only the matrix products: by default it also takes reductions, and the vmapped simulator's many
#: small sums over a machine's slices and matrix rows then run as library calls, slower than XLA's
#: own fused loops (docs/benchmarks.md, "Where a control step goes"). The networks' products stay with
#: YNNPACK.
CPU_FLAGS = {"xla_cpu_experimental_ynn_fusion_type": "dot"}


def _set_cpu_flags() -> None:
    flags = os.environ.get("XLA_FLAGS", "")
    extra = [f"--{name}={value}" for name, value in CPU_FLAGS.items() if name not in flags]
    if extra:
        os.environ["XLA_FLAGS"] = " ".join([flags, *extra]).strip()


def _register_gymnasium_env() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="mudpit.env.gym:MudPitEscapeEnv",
            vector_entry_point="mudpit.env.gym:MudPitEscapeVectorEnv",
        )


_set_cpu_flags()
_register_gymnasium_env()
