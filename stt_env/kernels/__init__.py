"""The compiled per-step kernels (numba, ``@njit(cache=True)``) behind every batch size.

Each kernel is a loop over envs and agents on plain arrays, doing for an env the same
floating-point operations in the same order as the numpy code it replaced (kept in
``tests/oracle_*.py`` as the test oracle), so results equal that code's and never depend on
the batch. Compiled code is cached next to these sources (``__pycache__``), so the compile is
paid once per install.
"""
