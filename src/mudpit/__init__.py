"""MudPit: an articulated road roller escaping slippery mud pits, in JAX (see SPEC.md)."""

__version__ = "0.1.0"
