"""Shared test set-up: the persistent JAX compilation cache keeps the suite inside its time budget."""

import os
from pathlib import Path

import jax
import pytest

_CACHE = Path(os.environ.get("MUDPIT_JAX_CACHE", Path(__file__).resolve().parents[1] / ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop JAX's in-memory compilation caches after each test module.

    Every compiled XLA program keeps its machine code mapped. The whole suite in one process compiles
    thousands of them and runs into the kernel's limit on memory mappings (vm.max_map_count, 65,530 by
    default): measured, the count passed 42,000 halfway through, and LLVM segfaulted in a compile near
    the end. Releasing them per module keeps the count bounded; the persistent cache above makes the
    recompiles of a later module cheap."""
    yield
    jax.clear_caches()
