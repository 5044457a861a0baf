"""Two-dimensional multi-phase weakly-compressible SPH solver (Qi et al. 2022, SPEC.md).

The solver knows particles, physics and time stepping only; experiments, references and tiers
live in :mod:`cases`.
"""

__version__ = "0.1.0"


def compute_threads() -> int:
    """The number of threads the solver's parallel kernels use in this process."""
    import numba

    return numba.get_num_threads()
