"""What a plug-in controller's exception becomes: a bounded, clean reason and the frames of the
user's own files.

A plug-in is somebody else's code, so everything it raises is treated as input: its message is
cut to :data:`MAX_MESSAGE` characters *before* anything else looks at it (a 10 MB message must
cost nothing), terminal escapes and other control characters are removed (a message cannot
recolour or rewrite the summary), an exception whose ``__str__`` itself raises is named by its
type, and the traceback keeps the frames in the user's files (file, line, function and the
source line), which the run's summary, ``--json`` and ``check`` show.
"""

from __future__ import annotations

import os
import re
import sysconfig
import traceback
from pathlib import Path
from typing import Any

__all__ = ["COMPILE_HINT", "MAX_MESSAGE", "clean", "safe_str", "describe", "user_frames", "full_traceback", "where"]

#: how a plug-in runs on the compiled engine, in one line (docs/plugins.md, "Compiled laws")
COMPILE_HINT = ("to run it compiled, give the class a compiled_law() returning hsmc_mj.CompiledLaw(law, params, state) "
                "of an @hsmc_mj.compilable.compilable law that its compute calls too (docs/plugins.md, \"Compiled laws\"; "
                "examples/compiled_plugin/)")

#: characters of a plug-in's exception message kept in a reason
MAX_MESSAGE = 500
#: frames of the user's files kept (the innermost ones)
MAX_FRAMES = 12
#: characters of one line of the ``--debug`` traceback, and lines of it in all
MAX_LINE, MAX_LINES = 2000, 400

# ANSI sequences (CSI, OSC, two-character escapes), then any other C0/C1 control and the
# Unicode bidirectional overrides, which reorder what a terminal shows
_ANSI = re.compile(r"\x1b\[[0-?]*[ -/]*[@-~]|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)?|\x1b[@-_]?")
_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")


def clean(text: str, limit: int = MAX_MESSAGE, one_line: bool = True) -> str:
    """``text`` cut to ``limit`` characters (saying how long it was) with terminal controls
    removed; on one line unless ``one_line`` is False (then newlines stay)."""
    total = len(text)
    text = text[: limit + 64]  # the cut first: nothing below ever sees a huge string
    text = _ANSI.sub("", text)
    if one_line:
        text = " ".join(_CONTROL.sub(" ", text).split())
    else:
        text = "\n".join(_CONTROL.sub(" ", line).rstrip() for line in text.split("\n"))
    if len(text) > limit or total > limit + 64:
        text = text[:limit].rstrip() + f"… ({total} characters in all)"
    return text


def safe_str(obj: Any, limit: int = MAX_MESSAGE) -> str:
    """``str(obj)``, bounded and clean; a ``__str__`` that raises or returns a non-string is
    the plug-in's mistake, said as such."""
    try:
        text = str(obj)
        if not isinstance(text, str):
            raise TypeError("__str__ returned a non-string")
    except BaseException as exc:  # noqa: BLE001 - even its SystemExit is only a message here
        return f"<its str() raised {type(exc).__name__}>"
    return clean(text, limit)


def describe(exc: BaseException) -> str:
    """``Type: message`` of a plug-in's exception, bounded and clean."""
    name = clean(type(exc).__qualname__, 120)
    text = safe_str(exc)
    return f"{name}: {text}" if text else name


def _library_roots() -> tuple[str, ...]:
    """Folders whose files are not the user's: hsmc-mj itself, the standard library and the
    installed packages (an installed plug-in's own folder is added back by the caller)."""
    paths = sysconfig.get_paths()
    roots = {str(Path(__file__).resolve().parents[1])}
    roots |= {str(Path(paths[k]).resolve()) for k in ("stdlib", "platstdlib", "purelib", "platlib") if k in paths}
    return tuple(sorted(roots))


_LIBRARY = _library_roots()


def _under(path: str, roots) -> bool:
    return any(path == r or path.startswith(r + os.sep) for r in roots)


def _is_users(filename: str, own: tuple[str, ...]) -> bool:
    if not filename or filename.startswith("<"):
        return False
    path = os.path.realpath(filename)
    return _under(path, own) or not _under(path, _LIBRARY)


def user_frames(tb, own: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """The traceback's frames in the user's files, outermost first: ``file`` (absolute),
    ``line``, ``function`` and ``code`` (the source line). ``own``: the plug-in's folders,
    the user's even inside site-packages."""
    frames = []
    for fs in traceback.extract_tb(tb):
        if _is_users(fs.filename, own):
            frames.append({"file": os.path.realpath(fs.filename), "line": fs.lineno,
                           "function": clean(fs.name or "?", 120), "code": clean(fs.line or "", 200)})
    return frames[-MAX_FRAMES:]


def where(frame: dict[str, Any]) -> str:
    """``file:line in function: code``, the file relative to the working folder when inside it."""
    path = frame["file"]
    try:
        rel = os.path.relpath(path)
        if not rel.startswith(".."):
            path = rel
    except ValueError:  # another drive
        pass
    code = f": {frame['code']}" if frame["code"] else ""
    return f"{path}:{frame['line']} in {frame['function']}{code}"


def full_traceback(exc: BaseException) -> str:
    """The whole traceback (chained exceptions too), every line bounded and clean: what
    ``hsmc-mj run --debug`` prints."""
    try:
        lines = traceback.TracebackException.from_exception(exc).format()
        out = []
        for chunk in lines:
            for line in chunk.rstrip("\n").split("\n"):
                out.append(clean(line, MAX_LINE, one_line=False))
                if len(out) >= MAX_LINES:
                    out.append(f"… (cut at {MAX_LINES} lines)")
                    return "\n".join(out)
        return "\n".join(out)
    except BaseException as err:  # noqa: BLE001 - a traceback of a hostile exception
        return f"(the traceback could not be formatted: {type(err).__name__})"
