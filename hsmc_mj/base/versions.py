"""The package's version and the versions a run's results depend on (reports, recordings and
study folders carry them)."""

__version__ = "0.1.0"


def versions() -> dict[str, str]:
    """The versions a run's results depend on (its reports and recordings carry them)."""
    import platform

    import mujoco
    import numpy

    return {"hsmc_mj": __version__, "mujoco": mujoco.__version__, "numpy": numpy.__version__,
            "python": platform.python_version()}
