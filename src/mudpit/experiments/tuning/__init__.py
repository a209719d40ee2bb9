"""Hyperparameter studies (``mudpit tune``): the validation pits, each algorithm's search space, the
Optuna study and its summary."""
