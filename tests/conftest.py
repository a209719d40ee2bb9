"""Shared test set-up: the persistent JAX compilation cache keeps the suite inside its time budget."""

import os
from pathlib import Path

#: The tests run small programs whose cost is compiling them, not running them: JAX's switch for "not much
#: optimisation work" (LLVM at level 0, no expensive passes; Flax's tests do the same) cuts the compile
#: time of calibrate's tiny fit from 61 s to 45 s on this CPU. Set before jax is imported, so that the
#: subprocesses the tests start inherit it and every program of a comparison is compiled alike.
os.environ["JAX_DISABLE_MOST_OPTIMIZATIONS"] = "1"

import jax
import pytest

_CACHE = Path(os.environ.get("MUDPIT_JAX_CACHE", Path(__file__).resolve().parents[1] / ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
# every program, the small ones too: a process the tests start compiles some 170 of them (measured in a
# study worker, beside two trainings: 16.5 s of compiles, 9.2 s with the small ones read from the disk)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_disable_most_optimizations", True)  # in case a plugin imported jax first
#: The same cache, and the same device count, for every process the tests start (a ``mudpit`` command,
#: a study's worker, a reproduce), so that a program compiled in one is read from the disk in the
#: others. Without the cache's variable a ``mudpit`` child used its own (~/.cache/mudpit/jax); without
#: the device count it showed each core as a device (cli.expose_cpu_cores), depending on whether a CLI
#: test had run in this process first, and split two seeds over two devices with ``pmap``: another
#: program than the one-device ``jit`` of the same training here (the split is tested on its own, in
#: tests/experiments/training/test_train.py). Set before JAX starts its backend.
os.environ["JAX_COMPILATION_CACHE_DIR"] = str(_CACHE)
os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
_FLAGS = os.environ.get("XLA_FLAGS", "")
if "xla_force_host_platform_device_count" not in _FLAGS:
    os.environ["XLA_FLAGS"] = f"{_FLAGS} --xla_force_host_platform_device_count=1".strip()


#: Memory mappings above which the compiled programs are dropped (the kernel's default limit is 65,530).
MAX_MAPPINGS = 30_000


def _memory_mappings() -> int | None:
    """This process's memory mappings, where the OS says (Linux); None elsewhere."""
    try:
        with open(f"/proc/{os.getpid()}/maps") as maps:
            return sum(1 for _ in maps)
    except OSError:
        return None


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop JAX's in-memory compilation caches after a test module once they hold too much.

    Every compiled XLA program keeps its machine code mapped. The whole suite in one process compiles
    thousands of them and runs into the kernel's limit on memory mappings (vm.max_map_count, 65,530 by
    default): measured, the count passed 42,000 halfway through, and LLVM segfaulted in a compile near
    the end. Releasing them when the count passes MAX_MAPPINGS keeps it bounded, and keeps the programs
    that later modules share (the environment tests' session-wide reset and step) while it is low; the
    persistent cache above makes the recompiles after a release cheap. Where the count is unknown, the
    caches are dropped after every module."""
    yield
    mappings = _memory_mappings()
    if mappings is None or mappings > MAX_MAPPINGS:
        jax.clear_caches()
