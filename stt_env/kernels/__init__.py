"""The compiled per-step kernels (numba, ``@njit(cache=True)``) behind every batch size.

(:func:`~stt_env.kernels.observe.observe_envs` is a Python function picking the observation
kernel of a dimension and field set, so that only the variants in use compile.)

Each kernel is a loop over envs and agents on plain arrays, doing for an env the same
floating-point operations in the same order as the numpy code it replaced (kept in
``tests/oracle_*.py`` as the test oracle), so results equal that code's and never depend on
the batch. Compiled code is cached next to these sources (``__pycache__``), so the compile is
paid once per install.

The step kernels are compiled without numba's runtime (``_nrt=False``): they allocate nothing
(outputs and scratch arrays are passed in, e.g.
:attr:`~stt_env.dynamics.contacts.ArenaGeometry.workspace`), so numba neither counts
references to the arrays inside them (measured ~80 % of a contact resolution's time with the
small helpers inlined) nor wraps each array argument of a call in a new MemInfo (~100 ns per
argument at B = 1). Sorting on x (the sweeps) is an insertion sort into scratch for the same
reason. Results are unchanged, bit for bit.

The random disturbance is drawn in its kernel from each env's numpy generator, through the bit
generator's C ``next_double`` called by address (:mod:`.bitgen`): numpy's numbers, bit for bit.

numba checks a cached kernel against its own source file only: after editing a helper that is
inlined from another module (``contacts``, ``trig``, ``bitgen``), clear the ``__pycache__`` of
this package (or touch the kernels that use it) before timing or testing. An install replaces
every file, so users never meet a stale kernel.
"""
