"""What a model must pass before a run uses it: its MJCF file and every file it names
(``<include>``, meshes, textures) regular files of bounded size, checked where MuJoCo will open
them (MuJoCo would read ``/dev/zero`` or a FIFO forever), every number it writes finite, and
its compiled numbers finite.
:class:`hsmc_mj.plant.model.Plant` calls both."""

from __future__ import annotations

import os
import re
from pathlib import Path

import mujoco
import numpy as np

from ..base.safe_input import InputError, read_bounded
from ..errors import ModelError

__all__ = ["check_model_files", "non_finite_fields", "read_bounded_size", "MAX_MJCF_BYTES", "MAX_ASSET_BYTES",
           "MAX_ASSET_CELLS", "MAX_BODIES"]


#: an MJCF file larger than this is refused (the shipped ones are a few KiB)
MAX_MJCF_BYTES = 16 << 20
#: an asset (mesh, texture, included file) larger than this is refused
MAX_ASSET_BYTES = 512 << 20
#: a height field's or texture's cells (declared, or a PNG's pixels) beyond this are refused:
#: MuJoCo allocates them as it compiles (the shipped models have none; a 4096 x 4096 map passes)
MAX_ASSET_CELLS = 1 << 25
#: copies one <replicate> may make
MAX_REPLICATE = 100_000
#: bodies a model may have (with its includes and replicates): MuJoCo's XML load grows as their
#: square (10 000 sibling bodies 3 s, 100 000 more than 12 minutes, a stop signal unheard
#: meanwhile: found by an audit); the class's plants have a handful, dm_control's humanoid 14
MAX_BODIES = 5_000


def _float_fields(obj) -> list[str]:
    """Names of the float arrays and floats of a MuJoCo struct (cached per type)."""
    cache = _FLOAT_FIELDS.get(type(obj))
    if cache is None:
        cache = []
        for name in dir(obj):
            if name.startswith("_"):
                continue
            try:
                value = getattr(obj, name)
            except Exception:
                continue
            if isinstance(value, float) or (isinstance(value, np.ndarray) and value.dtype.kind == "f"):
                cache.append(name)
        _FLOAT_FIELDS[type(obj)] = cache
    return cache


_FLOAT_FIELDS: dict[type, list[str]] = {}


def non_finite_fields(model: mujoco.MjModel) -> list[str]:
    """The model's float fields (``actuator_gear``, ``opt.gravity``, ...) holding NaN or inf."""
    bad = []
    for prefix, obj in (("", model), ("opt.", model.opt)):
        for name in _float_fields(obj):
            value = getattr(obj, name)
            if not np.all(np.isfinite(value)):
                bad.append(prefix + name)
    return bad


def check_model_files(path: Path) -> None:
    """Refuse an MJCF file, or a file it names (``<include file=>``, meshes, textures), that is
    not a regular file of bounded size: MuJoCo would read ``/dev/zero`` or a FIFO forever.

    Each name is checked where MuJoCo will open it. An ``<include>``, at any depth, is tried
    first relative to the *main* model's folder and only then relative to the including file's
    folder (MuJoCo 4.0.1, found by experiment: with ``b.xml`` in both, ``sub/a.xml``'s
    ``<include file="b.xml"/>`` loads the main folder's; a FIFO there blocks MuJoCo's load).
    Assets are tried in the compiler's ``meshdir``/``texturedir``/``assetdir`` and the folders
    above; a name that exists nowhere is left to MuJoCo to report."""
    import xml.etree.ElementTree as ET

    main = Path(path)
    seen: set[Path] = set()
    todo = [main]
    asset_dirs: list[Path] = []  # the compiler's folders, from any file (MuJoCo merges includes into one model)
    bodies = 0
    while todo:
        current = todo.pop()
        if current in seen or len(seen) > 256:
            continue
        seen.add(current)
        try:
            data = read_bounded(current, MAX_MJCF_BYTES)
        except InputError as exc:
            what = "the model file" if current == main else f"the file {current} included by the model"
            raise ModelError(f"{what} {exc}") from None
        try:
            root = ET.fromstring(data)
        except (ET.ParseError, ValueError):
            continue  # MuJoCo reports its own parse error
        asset_dirs += _compiler_dirs(root, main.parent)
        bodies += _bodies(root)
        if bodies > MAX_BODIES:
            raise ModelError(f"the model has more than {MAX_BODIES} bodies (with its includes and replicates), "
                             f"at most {MAX_BODIES} are accepted (MuJoCo's load time grows as their square: minutes for 100 000)")
        suspect = _NAN_OR_INF.search(data) is not None  # most files hold neither word: no scan
        for index, element in enumerate(root.iter()):
            _check_declared_size(element)
            if suspect:
                _check_finite(element, index, root, data, current if current != main else None)
            name = element.get("file")
            if not name:
                continue
            if element.tag == "include":
                found = _first_existing(name, [main.parent, current.parent])
                if found is not None:
                    todo.append(found)
                continue
            found = _first_existing(name, [*asset_dirs, main.parent, current.parent])
            if found is not None:
                try:
                    read_bounded_size(found, MAX_ASSET_BYTES)
                except InputError as exc:
                    raise ModelError(f"the file {found} named by <{element.tag} file=...> {exc}") from None
                if element.tag in ("texture", "hfield") and found.suffix.lower() == ".png":
                    _check_png_size(found, element.tag)


def _bodies(root) -> int:
    """The bodies under ``root``, each ``<replicate>``'s as many times as it copies them (a
    stack, not recursion: a model may nest thousands of bodies)."""
    total, todo = 0, [(root, 1)]
    while todo:
        element, copies = todo.pop()
        for child in element:
            times = copies * (max(1, _int(child, "count")) if child.tag == "replicate" else 1)
            total += times if child.tag == "body" else 0
            todo.append((child, times))
    return total


def _check_declared_size(element) -> None:
    """Refuse a height field, texture or replicate that its attributes, a few bytes in the
    file, make MuJoCo allocate gigabytes for as it compiles (a 20000 x 20000 height field is
    1.6 GB of floats and more of collision data)."""
    tag = element.tag
    if tag == "hfield" and element.get("nrow") and element.get("ncol"):
        _refuse_cells(_int(element, "nrow") * _int(element, "ncol"), "<hfield nrow= ncol=>", element)
    elif tag == "texture" and element.get("width") and element.get("height"):
        faces = 6 if element.get("type") in ("cube", "skybox") else 1
        _refuse_cells(_int(element, "width") * _int(element, "height") * faces, "<texture width= height=>", element)
    elif tag == "replicate" and element.get("count") and _int(element, "count") > MAX_REPLICATE:
        raise ModelError(f"<replicate count={element.get('count')}> makes more than {MAX_REPLICATE} copies")


#: a number MuJoCo's reader (strtod) takes for NaN or inf: ``nan``, ``-Inf``, ``nan(1)``, ``infinity``
_NON_FINITE = re.compile(r"(?<!\S)[+-]?(?:nan(?:\([^)\s]*\))?|inf(?:inity)?)(?!\S)", re.IGNORECASE)
#: the bytes of a file that may hold one (else its attributes are not scanned)
_NAN_OR_INF = re.compile(rb"nan|inf", re.IGNORECASE)
#: attributes that hold a name, a path or text, never a number (``<body name="inf">`` is fine)
_TEXT_ATTRIBUTES = frozenset(
    "name class childclass prefix model content_type key value plugin instance target objname refname "
    "objtype reftype actuator body body1 body2 camera geom geom1 geom2 hfield joint joint1 joint2 "
    "jointinparent material mesh site site1 site2 sidesite slidersite cranksite refsite skin tendon "
    "tendon1 tendon2 texture subtree1 subtree2 meshdir texturedir assetdir".split())


def _check_finite(element, index: int, root, data: bytes, included: Path | None) -> None:
    """Refuse a NaN or inf written in an attribute (``<inertial mass="nan">``, ``size="inf"``),
    naming the element, its line and the attribute. MuJoCo loads most of them (it only warns
    "XML contains a 'NaN'", naming nothing) or fails on what follows from them ("mass and
    inertia ... must be larger than mjMINVAL"); refused here, MuJoCo never reads them."""
    if element.tag in ("text", "config"):  # <text data=> and a plug-in's <config value=> are text
        return
    for attr, value in element.attrib.items():
        if attr in _TEXT_ATTRIBUTES or attr.startswith("file"):
            continue
        found = _NON_FINITE.search(value)
        if found is None:
            continue
        where = f"the file {included} included by the model, " if included is not None else ""
        name = element.get("name")
        shown = value if len(value) <= 80 else f"... {found.group()} ..."
        raise ModelError(f"{where}line {_line_of(data, index)}: <{element.tag}"
                         f"{f' name={name!r}' if name else ''}>{_in_named_parent(root, element)} has "
                         f"{attr}=\"{shown}\"; expected a finite number (NaN and inf are refused)")


def _line_of(data: bytes, index: int) -> int | str:
    """The line of the ``index``-th element (document order) of an MJCF text: ElementTree keeps
    no lines, so the text is parsed once more on this error path only."""
    from xml.parsers import expat

    parser, seen, line = expat.ParserCreate(), [0], []

    def start(tag, attrs):
        if seen[0] == index:
            line.append(parser.CurrentLineNumber)
            raise StopIteration
        seen[0] += 1

    parser.StartElementHandler = start
    try:
        parser.Parse(data, True)
    except (StopIteration, expat.ExpatError):
        pass
    return line[0] if line else "?"


def _in_named_parent(root, element) -> str:
    """`` in <body name='rod'>`` for an unnamed element inside a named body (an ``<inertial>``), else ''."""
    if element.get("name"):
        return ""
    parents = {child: parent for parent in root.iter() for child in parent}
    parent = parents.get(element)
    while parent is not None and not parent.get("name"):
        parent = parents.get(parent)
    return f" in <{parent.tag} name={parent.get('name')!r}>" if parent is not None else ""


def _int(element, attr: str) -> int:
    try:
        return max(0, int(float(element.get(attr))))
    except (TypeError, ValueError, OverflowError):
        return 0  # not a number: MuJoCo reports it


def _refuse_cells(cells: int, what: str, element) -> None:
    if cells > MAX_ASSET_CELLS:
        name = element.get("name") or element.get("file") or "unnamed"
        raise ModelError(f"{what} of {name!r} declares {cells} cells, which MuJoCo would allocate as it "
                         f"compiles the model; at most {MAX_ASSET_CELLS} are accepted")


def _check_png_size(path: Path, tag: str) -> None:
    """A PNG's width and height from its header (a small PNG can decode to gigabytes)."""
    with open(path, "rb") as fh:
        head = fh.read(24)
    if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
        width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
        if width * height > MAX_ASSET_CELLS:
            raise ModelError(f"the PNG {path} named by <{tag} file=...> is {width} x {height} pixels, which MuJoCo "
                             f"would decode as it compiles the model; at most {MAX_ASSET_CELLS} are accepted")


def _first_existing(name: str, folders: list[Path]) -> Path | None:
    """The first ``folder / name`` that exists (as a link, a FIFO, anything): where MuJoCo opens it."""
    for folder in folders:
        candidate = folder / name
        if os.path.lexists(candidate):
            return candidate
    return None


def _compiler_dirs(root, main_folder: Path) -> list[Path]:
    """The compiler's asset folders named in one MJCF file (relative to the main model's folder)."""
    return [main_folder / compiler.get(attr) for compiler in root.iter("compiler")
            for attr in ("meshdir", "texturedir", "assetdir") if compiler.get(attr)]


def read_bounded_size(path: Path, limit: int) -> None:
    """Check that ``path`` is a regular file of at most ``limit`` bytes (without reading it)."""
    import stat

    try:
        info = os.stat(path)
    except OSError as exc:
        raise InputError(f"cannot be read: {exc.strerror}") from None
    if not stat.S_ISREG(info.st_mode):
        raise InputError("is not a regular file")
    if info.st_size > limit:
        raise InputError(f"is {info.st_size} bytes; at most {limit} bytes are read")
