"""Plug-in controllers that misbehave, for tests/test_plugin_faults.py. Each does its harm at its
``after``-th call (earlier calls return u = 0, so the run has rows before it). Lines marked
``# LINE: <tag>`` are found by the tests (they read this file to know where each one raises)."""

import os
import sys
import time

import numpy as np

import faults_helper  # modules beside this file
from hsmc_mj.compilable import compilable
from lqr_plugin import PluginLQR


class Base:
    needs_dynamics = False

    def __init__(self, context, after=5, marker=None):
        self.after = after
        self.marker = marker
        self.calls = 0

    def harm(self):
        self.calls += 1
        return self.calls > self.after


class RaisesInHelper(Base):
    """Raises in the sibling module, called from here."""

    def compute(self, x, f, b):
        if self.harm():
            faults_helper.fail("the law broke")  # LINE: compute calls helper
        return 0.0


class Linear(PluginLQR):
    """The LQR of lqr_plugin.py (imported from beside this file), its u returned as a float
    (the reference) or as np.array([u]) and the like."""

    def __init__(self, context, form="float"):
        super().__init__(context, Q=[100, 1, 100, 1, 10, 1], R=0.01)
        self.form = form

    def compute(self, x, f, b):
        u = super().compute(x, f, b) + faults_helper.GAIN
        if self.form == "array1":
            return np.array([u])
        if self.form == "array11":
            return np.array([[u]])
        if self.form == "scalar":
            return np.float64(u)
        return u


class WritesIntoX(Linear):
    """The same law, then it scribbles over its x."""

    def compute(self, x, f, b):
        u = super().compute(x, f, b)
        x[0] = 123.0
        x[1] = -7.0
        return u


class Exits(Base):
    """Raises a BaseException of the kind named, in compute, reset or __init__."""

    def __init__(self, context, kind="SystemExit", where="compute", **kw):
        super().__init__(context, **kw)
        self.kind, self.where = kind, where
        if where == "init":
            self.raise_it()

    def raise_it(self):
        if self.kind == "SystemExit":
            sys.exit(0)  # LINE: sys.exit
        if self.kind == "KeyboardInterrupt":
            raise KeyboardInterrupt  # LINE: KeyboardInterrupt
        if self.kind == "GeneratorExit":
            raise GeneratorExit  # LINE: GeneratorExit
        raise Custom("a BaseException of its own")  # LINE: Custom

    def reset(self):
        if self.where == "reset":
            self.raise_it()

    def compute(self, x, f, b):
        if self.where == "compute" and self.harm():
            self.raise_it()
        return 0.0


class Custom(BaseException):
    pass


class Hostile(Base):
    """What must still be the plug-in's failure, never an internal error."""

    layer_names = ("s",)

    def __init__(self, context, what="huge_u", **kw):
        super().__init__(context, **kw)
        self.what = what
        self.layers = [0.0]

    def compute(self, x, f, b):
        if not self.harm():
            return 0.0
        if self.what == "layers":
            self.layers = [0.0, 1.0]
            return 0.0
        if self.what == "huge_u":
            return 10**400
        if self.what == "bad_str":
            raise BadStr()  # LINE: bad_str
        if self.what == "huge_message":
            raise ValueError("\x1b[2J\x1b[31mred alert\x07\r" + "y" * 10_000_000)  # LINE: huge_message
        if self.what == "array":
            return np.zeros(3)
        return 0.0

    @property
    def parts(self):
        if self.what == "property" and self.calls > self.after:
            raise AttributeError("parts are not ready")  # LINE: property
        return [0.0, 0.0, 0.0]


class BadStr(Exception):
    def __str__(self):
        raise RuntimeError("no str for you")


class Stuck(Base):
    """Computes normally, then never returns: it writes its marker file and sleeps, or spins."""

    def __init__(self, context, how="sleep", **kw):
        super().__init__(context, **kw)
        self.how = how

    def compute(self, x, f, b):
        if self.harm():
            with open(self.marker, "w") as fh:
                fh.write(str(os.getpid()))
            if self.how == "sleep":
                while True:
                    time.sleep(3600)
            while True:
                pass
        return -20.0 * x[0] - 2.0 * x[1]


class CompiledLawRaises(Base):
    """Offers a compiled law, but asking for it raises."""

    def compute(self, x, f, b):
        return 0.0

    def compiled_law(self):
        raise NotImplementedError("no numba here")  # LINE: compiled_law


@compilable
def _returns_a_float(x, f, b, params, state, parts, layers, surfaces):
    return 0.0  # not (status, u)


class CompiledLawWrong(Base):
    """compiled_law() returns something the kernel cannot take: ``what`` says which."""

    def __init__(self, context, what="number", **params):
        super().__init__(context, **params)
        self.what = what

    def compute(self, x, f, b):
        return 0.0

    def compiled_law(self):
        from hsmc_mj import CompiledLaw

        return {"number": 42, "lambda": CompiledLaw(lambda *a: (0, 0.0), (), np.zeros(1)),
                "state": CompiledLaw(_returns_a_float, (), [0.0]),
                "returns_a_float": CompiledLaw(_returns_a_float, (), np.zeros(1))}[self.what]
