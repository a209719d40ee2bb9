"""Experiments layer: figures, reports and (later) training and evaluation runs."""
