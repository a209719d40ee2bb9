"""Shared test set-up: the persistent JAX compilation cache keeps the suite inside its time budget."""

import os
from pathlib import Path

import jax

_CACHE = Path(os.environ.get("MUDPIT_JAX_CACHE", Path(__file__).resolve().parents[1] / ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
