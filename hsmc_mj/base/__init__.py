"""The ground floor: the vocabulary every other floor shares, importing nothing of hsmc_mj.

:mod:`~hsmc_mj.base.versions` (the versions a result depends on), :mod:`~hsmc_mj.base.safe_input`
(bounded reads, a YAML loader that limits aliases), :mod:`~hsmc_mj.base.expr` (arithmetic on pi
in values), :mod:`~hsmc_mj.base.config` (the pydantic value types and parts every config
shares), :mod:`~hsmc_mj.base.jsonable` (results as strict JSON) and :mod:`~hsmc_mj.base.console`
(tables printed whole). With :mod:`hsmc_mj.errors`, :mod:`hsmc_mj.compilable` and
:mod:`hsmc_mj.palette` it is what every floor above may import (docs/architecture.md).
"""
