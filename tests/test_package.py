"""``import mudpit`` registers the Gymnasium environment cheaply, and ``"mudpit:MudPitEscape-v0"`` needs no
import at all (each in a fresh interpreter, so nothing this test session imported can help)."""

import os
import subprocess
import sys

from tests.helpers import EASY


def _run(code: str, **extra_env: str) -> str:
    # The suite's compilation cache comes with the environment (tests/conftest.py), so the settling
    # program is compiled once. XLA_FLAGS is dropped, so that each check starts where a user's
    # interpreter starts.
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"} | extra_env
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_import_mudpit_registers_without_loading_jax():
    """The registration costs no JAX import; ``gymnasium.make("MudPitEscape-v0")`` after it builds the
    environment (tests/env/test_gym.py makes it that way in this session)."""
    out = _run(
        "import sys, mudpit, gymnasium\n"
        "spec = gymnasium.spec('MudPitEscape-v0')\n"
        "print('jax' in sys.modules, 'mudpit.env' in sys.modules)\n"
        "print(spec.entry_point, spec.vector_entry_point)\n"
    )
    lines = out.split("\n")
    assert lines[0] == "False False"  # registration imported neither JAX nor the environment
    assert lines[1] == "mudpit.env.gym:MudPitEscapeEnv mudpit.env.gym:MudPitEscapeVectorEnv"


def test_import_sets_the_cpu_flags_and_a_users_own_flag_wins():
    """``import mudpit`` adds its XLA CPU flags (mudpit.CPU_FLAGS) before JAX starts, beside the user's
    other flags; a flag the user set keeps the user's value."""
    show = "import os, mudpit\nprint(os.environ['XLA_FLAGS'])\n"
    assert _run(show).split() == ["--xla_cpu_experimental_ynn_fusion_type=dot"]
    other = "--xla_force_host_platform_device_count=2"
    assert _run(show, XLA_FLAGS=other).split() == [other, "--xla_cpu_experimental_ynn_fusion_type=dot"]
    own = "--xla_cpu_experimental_ynn_fusion_type=dot,reduce"
    assert _run(show, XLA_FLAGS=own).split() == [own]


def test_module_prefixed_id_needs_no_import():
    out = _run(
        "import gymnasium\n"
        f"env = gymnasium.make('mudpit:MudPitEscape-v0', scenario_ids=['{EASY}'])\n"
        "obs, info = env.reset(seed=0)\n"
        "print(type(env.unwrapped).__name__, obs.shape, info['scenario_id'])\n"
    )
    assert out.strip() == f"MudPitEscapeEnv (9,) {EASY}"
