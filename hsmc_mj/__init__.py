"""hsmc-mj: a MuJoCo physics-in-the-loop testbed for hierarchical sliding-mode control.

Built around Qian, Liu & Yi (2009), "Robust sliding mode control for a class of underactuated
systems with mismatched uncertainties", Proc. IMechE Part I 223, 785-795.
"""

from .base.versions import __version__, versions  # noqa: F401  (the public names)


def make_env(scenario, overrides=None, **kwargs):
    """A dm_env.Environment over a scenario's run, from a scenario file or a mapping as
    :func:`hsmc_mj.run` takes them (see :func:`hsmc_mj.env.make_env`; ``seed=`` seeds its
    episodes as dm_control's suite does, None: the scenario's seed; ``record=``, ``out=`` and
    ``log_every=`` record its episodes, by default every ``recording.log_every`` steps)."""
    from .env import make_env as _make_env

    return _make_env(scenario, overrides, **kwargs)


def scenario_policy(env):
    """The scenario's own controller as a policy ``observation -> action`` for a
    :func:`make_env` environment or a Gymnasium wrapper of one (see
    :func:`hsmc_mj.env.scenario_policy`)."""
    from .env import scenario_policy as _scenario_policy

    return _scenario_policy(env)


#: the names ``__getattr__`` imports on first use (``dir(hsmc_mj)`` lists them)
_LAZY = ("run", "load", "load_study", "Report", "HsmcError", "ScenarioError", "RecordingError",
         "ControllerContext", "PluginFailure", "LAW_OK", "CompiledLaw", "ControlUndefined",
         "ackermann_surface", "gains_from_surface", "register")


def __dir__():
    return sorted({*globals(), *_LAZY})


def __getattr__(name):
    # the Python API (hsmc_mj.api: run, load, load_study) and its errors
    if name in ("run", "load", "load_study", "Report"):
        from . import api

        return getattr(api, name)
    if name in ("HsmcError", "ScenarioError", "RecordingError"):
        from . import errors

        return getattr(errors, name)
    # the plug-in API, imported on first use (``import hsmc_mj`` stays cheap)
    if name in ("ControllerContext", "PluginFailure"):
        from .kinds import plugins as plugin_controllers

        return getattr(plugin_controllers, name)
    if name in ("LAW_OK", "CompiledLaw", "ControlUndefined"):
        from .controllers import base

        return getattr(base, name)
    # design helpers a plug-in may use on context.A, context.B (what `poles:` does for the built-ins)
    if name == "ackermann_surface":
        from .controllers.single_layer import ackermann_surface

        return ackermann_surface
    if name == "gains_from_surface":
        from .controllers.hsmc import gains_from_surface

        return gains_from_surface
    if name == "register":
        from .kinds.registry import register

        return register
    raise AttributeError(f"module 'hsmc_mj' has no attribute {name!r}")
