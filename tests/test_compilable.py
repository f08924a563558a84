"""@compilable functions: the Python engine's function and numba's compilation of it agree
bit for bit, and a kernel's cache name follows the code it compiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hsmc_mj.loop import kernel
from hsmc_mj.compilable import compilable, fingerprint, is_compilable
from hsmc_mj.controllers.hsmc import B_VANISHES, DEN_VANISHES, HierarchicalSMC, hsmc_law
from hsmc_mj.controllers.lqr import LQR
from hsmc_mj.controllers.single_layer import SingleLayerSMC
from hsmc_mj.controllers.switching import switch


@pytest.fixture
def numba_jit():
    if (why := kernel.available()) is not None:
        pytest.skip(f"the compiled engine is not available: {why}")
    from hsmc_mj.compilable import compiled

    return compiled


def _controllers():
    A = np.zeros((6, 6))
    for i in range(3):
        A[2 * i, 2 * i + 1] = 1.0
    A[1::2, ::2] = [[2.0, -1.0, 0.0], [-3.0, 4.0, 0.0], [0.5, 0.2, 0.0]]
    B = np.array([0.0, 1.0, 0.0, -2.0, 0.0, 0.5])
    return [
        HierarchicalSMC([0, 1, 2], [3.0, 2.0, 1.0], [0.5, 2.0], 5.0, 1.0, [0.1, 0.1, 0.2], "robust", "sat", 0.05),
        HierarchicalSMC([2, 0, 1], [1.0, 2.0, 3.0], [1.5, 0.2], 2.0, 0.5, [0.1, 0.1, 0.2], "as_printed", "tanh", 0.1),
        SingleLayerSMC(A, B, np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), 3.0, 1.0, np.ones(3), "robust", "sign"),
        LQR(np.arange(1.0, 7.0), np.eye(6) * 2.0),
    ]


@pytest.mark.parametrize("index", range(4))
def test_each_law_compiled_gives_the_python_values(numba_jit, index):
    ctrl = _controllers()[index]
    law, params, state = ctrl.compiled_law()
    fast = numba_jit(law)
    rng = np.random.default_rng(index)
    for _ in range(200):
        x, f, b = rng.normal(size=6), rng.normal(size=3), rng.normal(size=3)
        if index == 0 and rng.random() < 0.2:
            b[1] = 0.0  # undefined: a b_i vanishes
        outs = [np.zeros(3), np.zeros(len(ctrl.layer_names)), np.zeros(3)]
        status, value = fast(x, f, b, params, state, *outs)
        try:
            u = ctrl.compute(x.tolist(), f.tolist(), b.tolist())
        except Exception:
            assert status in (B_VANISHES, DEN_VANISHES)
            continue
        assert status == 0 and value == u
        assert np.array_equal(outs[0], ctrl.parts, equal_nan=True) and np.array_equal(outs[1], ctrl.layers)  # the LQR's parts NaN
        assert np.array_equal(outs[2], ctrl.surfaces, equal_nan=True)


def test_switch_compiled_matches_python(numba_jit):
    fast = numba_jit(switch)
    for kind in (0, 1, 2):
        for s in (-2.0, -0.01, 0.0, 0.003, 1.5, math.inf, -math.inf):
            assert fast(kind, s, 20.0) == switch(kind, s, 20.0)


def test_the_fingerprint_follows_the_code_and_its_callees():
    assert is_compilable(hsmc_law) and fingerprint(hsmc_law) == fingerprint(hsmc_law)
    ns: dict = {"compilable": compilable, "LIMIT": 1.0}
    exec("@compilable\ndef inner(a):\n    return a * LIMIT\n\n@compilable\ndef outer(a):\n    return inner(a) + 1.0\n", ns)
    before = fingerprint(ns["outer"])
    ns["LIMIT"] = 2.0  # a global constant the callee reads: numba would freeze it
    assert fingerprint(ns["outer"]) != before


_PLUG = """
from hsmc_mj.compilable import compilable

@compilable
def law(a):
    return a + 1.0

@compilable
def other(a):
    return a + 2.0

def kernel(a):
    return law(a)
"""


def test_a_specialized_copy_is_found_again_by_its_objects_and_made_anew_for_other_code(numba_jit, monkeypatch,
                                                                                       tmp_path):
    """specialized() keeps a copy per (function, bound objects): the same objects again take no
    digests (every run of a process asks for its kernel), another law's or an edited law's do."""
    import importlib.util

    import hsmc_mj.compilable as C

    (tmp_path / "plug_law.py").write_text(_PLUG)
    spec = importlib.util.spec_from_file_location("plug_law", tmp_path / "plug_law.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    first = C.specialized(mod.kernel, law=numba_jit(mod.law))
    assert first(1.0) == 2.0
    digests = []
    real = C.fingerprint
    monkeypatch.setattr(C, "fingerprint", lambda fn: digests.append(fn) or real(fn))
    assert C.specialized(mod.kernel, law=numba_jit(mod.law)) is first and digests == []
    second = C.specialized(mod.kernel, law=numba_jit(mod.other))
    assert second is not first and digests and second(1.0) == 3.0  # another law: its own copy
    before = C.specialized(mod.kernel, law=mod.law)  # a plain function bound (not called here)
    mod.law.__code__ = mod.other.__code__  # the same function object, edited
    assert C.specialized(mod.kernel, law=mod.law) is not before
