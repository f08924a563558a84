"""One source for the loop's arithmetic: plain functions that CPython runs and numba compiles.

A function decorated with :func:`compilable` stays the plain Python function (the Python engine
calls it as it is, on lists and floats). :func:`compiled` builds its numba version lazily, on
first request, with ``njit(cache=True, nogil=True)``: importing this module (or the package)
never imports numba, which is optional (``pip install 'hsmc-mj[fast]'``).

A compilable function may call other compilable functions by their global names: its compiled
version is a copy of the function whose globals see the compiled versions of those callees
(the same code object, so numba's on-disk cache is keyed by the very same source and bytecode
in every process; no closure variables, whose pickles differ per process and would make every
process miss the cache).

Rules for the body (both engines run it): scalar arithmetic and indexing on sequences, ``for``
over ``range``, tuple unpacking, ``math`` functions, calls of other compilable functions. It
must not allocate per call (the compiled loop calls it every control step) or raise: a law that
is undefined at a state returns a status code (see :mod:`hsmc_mj.controllers.base`).
"""

from __future__ import annotations

import hashlib
import types
from typing import Callable, TypeVar

__all__ = ["compilable", "compiled", "is_compilable", "specialized", "fingerprint", "load_native", "native_loaded"]

F = TypeVar("F", bound=Callable)

_COMPILED: dict = {}  # python function -> its numba dispatcher


def compilable(fn: F) -> F:
    """Mark ``fn`` as written for both engines; returns ``fn`` itself (see the module doc)."""
    fn.__compilable__ = True  # type: ignore[attr-defined]
    return fn


def is_compilable(fn) -> bool:
    """Whether ``fn`` is a plain function marked with :func:`compilable`."""
    return bool(getattr(fn, "__compilable__", False))


def compiled(fn):
    """The numba dispatcher (``njit(cache=True, nogil=True, inline="always")``: inlined into
    its compiled callers, the kernel above all) of a :func:`compilable` function
    (or ``fn`` itself when it is a numba dispatcher already, e.g. a plug-in's own njit law).
    Imports numba; raises ImportError when it is missing."""
    if hasattr(fn, "py_func"):  # a numba dispatcher already
        return fn
    done = _COMPILED.get(fn)
    if done is not None:
        return done
    if not is_compilable(fn):
        raise TypeError(f"{getattr(fn, '__qualname__', fn)!r} is neither @compilable nor a numba dispatcher")
    from numba import njit

    namespace = dict(fn.__globals__)
    copy = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
    copy.__qualname__, copy.__module__, copy.__doc__ = fn.__qualname__, fn.__module__, fn.__doc__
    dispatcher = _COMPILED[fn] = njit(cache=True, nogil=True, inline="always")(copy)  # compiles at its first call
    for name in fn.__code__.co_names:  # the callees it names, seen through their compiled versions
        value = fn.__globals__.get(name)
        if is_compilable(value):
            namespace[name] = compiled(value)
    return dispatcher


def fingerprint(fn) -> str:
    """A digest of a function's code (bytecode, constants, names), the global constants it
    reads and the compilable callees it names, recursively: it changes when the function, a
    constant or a callee is edited."""
    seen: set = set()
    digest = hashlib.sha256()

    def add(f) -> None:
        f = getattr(f, "py_func", f)
        if f in seen:
            return
        seen.add(f)
        code = f.__code__
        digest.update(f"{f.__module__}.{f.__qualname__}".encode())
        digest.update(code.co_code)
        digest.update(repr(code.co_consts).encode())
        digest.update(repr(code.co_names).encode())
        for name in code.co_names:
            value = f.__globals__.get(name)
            if is_compilable(value) or hasattr(value, "py_func"):
                add(value)
            elif isinstance(value, (bool, int, float, str)):  # numba freezes global constants
                digest.update(f"{name}={value!r}".encode())

    add(fn)
    return digest.hexdigest()[:16]


_SPECIALIZED: dict = {}
_HELD: dict = {}  # _held_key -> (its dispatcher, the objects the key names)


def specialized(fn, **bound):
    """``njit(cache=True, nogil=True)`` of a copy of the plain function ``fn`` whose globals
    ``bound`` (names to numba dispatchers) replace ``fn``'s own, e.g. the control law a kernel
    calls. The copy's name carries the bound functions' :func:`fingerprint`, so that numba's
    on-disk cache holds one entry per bound law, found again by every process (a dispatcher
    passed as an argument instead would key the cache by an address that differs per process)
    and never confused with another law's (or with an edited law's, or the kernel's before an
    edit of a law it calls: numba itself only checks the caller's own source file)."""
    held = _held_key(fn, bound)
    if held in _HELD:  # these very objects again (every run of a process): no digests
        return _HELD[held][0]
    # fn's own fingerprint too: numba does not notice that a cached caller's callee changed
    # one digest of the bound globals: the name stays short enough for numba's cache files
    bound_tags = "_".join(_bound_tag(name, v) for name, v in sorted(bound.items()))
    tag = f"{fingerprint(fn)}_{hashlib.sha256(bound_tags.encode()).hexdigest()[:16]}"
    key = (fn, tag)
    done = _SPECIALIZED.get(key)
    if done is None:
        done = _SPECIALIZED[key] = _specialize(fn, tag, bound)
    _HELD[held] = (done, fn, fn.__code__, tuple(bound.values()),
                   tuple(getattr(getattr(v, "py_func", v), "__code__", None) for v in bound.values()))
    return done


def _specialize(fn, tag: str, bound: dict):
    from numba import njit

    namespace = dict(fn.__globals__)
    for name in fn.__code__.co_names:
        value = fn.__globals__.get(name)
        if is_compilable(value):
            namespace[name] = compiled(value)
    namespace.update(bound)
    copy = types.FunctionType(fn.__code__, namespace, f"{fn.__name__}__{tag}", fn.__defaults__, fn.__closure__)
    copy.__qualname__, copy.__module__, copy.__doc__ = f"{fn.__qualname__}__{tag}", fn.__module__, fn.__doc__
    return njit(cache=True, nogil=True)(copy)


def _held_key(fn, bound: dict) -> tuple:
    """The key of :func:`specialized`'s memo: the identities of ``fn``, its code and each bound
    object and its code (a function's ``__code__`` can be reassigned); the memo keeps the
    objects, so no identity is reused while its entry lives (identities, because hashing a
    numba type hashes its whole signature, slower than the digests). The fingerprints are
    digests of these objects' code and of the constants their modules held when first
    specialized; like :func:`compiled`, which keeps a function's dispatcher for the process,
    a later change of a module constant is not seen."""
    return (id(fn), id(fn.__code__)) + tuple(
        (name, id(v), id(getattr(getattr(v, "py_func", v), "__code__", None))) for name, v in sorted(bound.items()))


def _bound_tag(name: str, value) -> str:
    """A bound global's part of a specialized copy's name: a function's :func:`fingerprint`,
    or a digest of anything else's ``repr`` and signature (e.g. a numba ``ExternalFunction``)."""
    if hasattr(value, "__code__") or hasattr(value, "py_func"):
        return f"{name}_{getattr(value, '__name__', 'f')}_{fingerprint(value)}"
    text = f"{value!r}{getattr(value, 'sig', '')}"
    return f"{name}_{hashlib.sha256(text.encode()).hexdigest()[:8]}"


_native: list = []  # [None] once numba and libmujoco's symbols are loaded, [reason] if they cannot be


def load_native() -> str | None:
    """Import numba and make libmujoco's C functions callable by name from compiled code (the
    library the bindings already loaded); None when done, else why it cannot be."""
    if _native:
        return _native[0]
    import glob
    import os

    try:
        import llvmlite.binding as llvm
        import mujoco
        import numba  # noqa: F401
    except ImportError as exc:
        what = "numba is not installed" if exc.name in ("numba", "llvmlite") else f"{exc.name} cannot be imported"
        _native.append(f"{what}; pip install 'hsmc-mj[fast]' for the compiled engine")
        return _native[0]
    libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.so*")))
    if not libs:
        _native.append("libmujoco was not found beside the mujoco package")
        return _native[0]
    llvm.load_library_permanently(libs[0])
    _native.append(None)
    return None


def native_loaded() -> bool:
    """Whether :func:`load_native` has loaded numba in this process (a compiled run did)."""
    return _native == [None]
