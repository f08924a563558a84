"""The region-of-attraction map as a Rerun recording: one tensor per panel and quantity.

``roa/<panel>/success`` (1 settled, 0 not, NaN not run) and ``roa/<panel>/settle_time``
(seconds, NaN where it did not settle) are (ny, nx) tensors over the study's grid, with the
axes' keys as dimension names; ``roa/axes`` is a text document (JSON) with the grid values and
the title. The file is written under a temporary name and renamed when complete.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

__all__ = ["log_roa_rrd"]


def log_roa_rrd(grids: dict[str, dict[str, np.ndarray]], x: str, y: str, xs: list[float], ys: list[float],
                path: Path, title: str) -> Path:
    import rerun as rr

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    rec = rr.RecordingStream("hsmc-mj-roa")  # its own stream: no global recording touched
    rec.save(str(tmp))
    try:
        for name, g in grids.items():
            for quantity, key in (("success", "success"), ("settle_time", "settle")):
                rec.log(f"roa/{name}/{quantity}", rr.Tensor(np.asarray(g[key], dtype=float), dim_names=(y, x)), static=True)
        doc = {"title": title, "x": x, "y": y, "xs": list(map(float, xs)), "ys": list(map(float, ys)), "panels": list(grids)}
        rec.log("roa/axes", rr.TextDocument(json.dumps(doc)), static=True)
        rec.flush()
        rec.disconnect()
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
