"""MuJoCo's profiling timers off while the compiled engine steps.

MuJoCo (4.x) times the stages of every step into ``mjData.timer`` with the system clock when no
``mjcb_time`` callback is installed. For the paper's small model those clock reads are a third
of a bare ``mj_step``: 1.9-2.2 us an Euler step with them, 1.2-1.4 us without, on this project's
hosts (bench/RESULTS.md, 2026-12-24). A run never reads the timers (nothing in hsmc-mj does), so
while the compiled engine runs, :func:`timers_off` installs a compiled time callback that returns
0 (the timers then hold zeros), and puts back MuJoCo's own clock afterwards. The physics does
not depend on the timers: the steps are the same, bit for bit.

- A callback someone else installed (``mujoco.set_mjcb_time``) is left as it is: their clock.
- The callback is one for the whole process (libmujoco's global), so runs in several threads at
  once share one installation, counted: the last to end puts the clock back.
- The Python engine keeps MuJoCo's clock: it never loads numba, and its step costs ~13 us anyway.
"""

from __future__ import annotations

import threading
from contextlib import contextmanager

import mujoco

__all__ = ["timers_off", "zero_clock", "active"]

_lock = threading.Lock()
_users = 0  # runs inside timers_off now
_callback: list = []  # [ctypes pointer, numba cfunc]: the compiled callback, kept alive


def _no_time() -> float:
    return 0.0


def zero_clock():
    """The compiled time callback that returns 0 (a ctypes function pointer, made once per
    process; numba's cfunc, cached on disk)."""
    if not _callback:
        import ctypes

        from numba import cfunc, types

        fn = cfunc(types.float64(), cache=True)(_no_time)
        _callback.extend([ctypes.CFUNCTYPE(ctypes.c_double)(fn.address), fn])
    return _callback[0]


def active() -> bool:
    """Whether MuJoCo's timers are off now (this module's callback is the one installed)."""
    return bool(_callback) and mujoco.get_mjcb_time() is _callback[0]


@contextmanager
def timers_off():
    """MuJoCo's profiling timers off inside the block (see the module doc); nested and
    concurrent blocks share one installation."""
    global _users
    with _lock:
        if _users == 0 and mujoco.get_mjcb_time() is None:
            try:
                mujoco.set_mjcb_time(zero_clock())
            except Exception:  # noqa: BLE001 - only a speed-up: without it MuJoCo times as shipped
                pass
        _users += 1
    try:
        yield
    finally:
        with _lock:
            _users -= 1
            if _users == 0 and active():  # ours, not replaced by someone meanwhile
                mujoco.set_mjcb_time(None)
