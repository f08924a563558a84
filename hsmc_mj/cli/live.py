"""The live options of ``hsmc-mj run`` (--spawn, --connect, --serve-web, --realtime) and the
``hsmc-mj view`` command (MuJoCo's interactive viewer)."""

from __future__ import annotations

from ..errors import ScenarioError


def err_console():
    from .guard import err_console as console

    return console

__all__ = ["start_live", "attach_pacer", "realtime_factor"]


def start_live(spawn: bool, connect: str | None, serve_web: bool, web_port: int | None, grpc_port: int | None, console):
    """(Live target or None, WebServer or None) for the options given (ScenarioError if they clash)."""
    from ..viewing import live

    chosen = [name for name, on in (("--spawn", spawn), ("--connect", connect is not None), ("--serve-web", serve_web)) if on]
    if len(chosen) > 1:
        raise ScenarioError(chosen[1], None, f"choose one of --spawn, --connect and --serve-web; got {', '.join(chosen)}")
    if web_port is not None and not serve_web:
        raise ScenarioError("--web-port", None, "applies only with --serve-web")
    if grpc_port is not None and not (spawn or serve_web):
        raise ScenarioError("--grpc-port", None, "applies only with --spawn or --serve-web (--connect takes a URL)")
    if connect is not None:
        target = live.Live(live.check_url(connect), "connect")
        if not live.reachable(target.url):  # Rerun retries, then drops the stream: say so now
            err_console().print(f"hsmc-mj: warning: nothing listens at {connect} yet; the run goes on, "
                                "and the stream reaches a viewer only if one starts there within seconds", highlight=False, soft_wrap=True)
        return target, None
    if spawn:  # None (and a warning) if the viewer cannot start here: the run goes on without it
        warn = lambda text: err_console().print(text, highlight=False, soft_wrap=True)  # noqa: E731
        return live.spawn_viewer(grpc_port if grpc_port is not None else live.SPAWN_PORT, warn), None
    if serve_web:
        server = live.WebServer(web_port or 0, grpc_port or 0)
        console.print(f"serving the live run in Rerun's web viewer: {server.url}", highlight=False, soft_wrap=True)
        console.file.flush()
        return server.live, server
    return None, None


def realtime_factor(realtime: bool, factor: float | None, option: str = "--realtime/--realtime-factor") -> float | None:
    """The pacing factor (None: as fast as it goes); --realtime-factor implies --realtime. A
    factor below :data:`~hsmc_mj.loop.pacing.MIN_FACTOR` (or not finite) is refused, naming
    ``option``."""
    from ..loop.pacing import MIN_FACTOR

    if factor is None:
        return 1.0 if realtime else None
    if not (MIN_FACTOR <= factor < float("inf")):
        raise ScenarioError(option, None, f"expected a finite factor of at least {MIN_FACTOR:g} (1: real time, 0.1: ten "
                            f"times slower; at {MIN_FACTOR:g} a 1 ms control step already takes "
                            f"{1e-3 / MIN_FACTOR:g} s of wall time), got {factor:g}")
    return factor


def attach_pacer(sim, factor: float, on_step=None, on_finish=None):
    """Pace ``sim`` (first among its observers: what it adds reaches the recorder's finish)."""
    from ..loop.pacing import Pacer

    pacer = Pacer(factor, on_step, on_finish)
    sim.observers.insert(0, pacer)
    return pacer
