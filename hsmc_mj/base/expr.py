"""A small, safe arithmetic parser for numbers written in scenarios (``pi/6``, ``-pi/36``, ``2*pi``).

The expression is parsed with :mod:`ast` and evaluated by walking an explicit whitelist of nodes:
numbers, the names ``pi``, ``tau``, ``e`` and ``deg`` (pi/180, so ``10*deg`` reads as degrees),
``+ - * / **`` and parentheses. Nothing is ever passed to ``eval``.
"""

from __future__ import annotations

import ast
import math
import operator

__all__ = ["ExpressionError", "parse_number"]

_NAMES = {"pi": math.pi, "tau": math.tau, "e": math.e, "deg": math.pi / 180.0}
_BINARY = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}


class ExpressionError(ValueError):
    """An expression that is not plain arithmetic on numbers and ``pi``."""


def _evaluate(node: ast.AST) -> float:
    if isinstance(node, ast.Expression):
        return _evaluate(node.body)
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id in _NAMES:
        return _NAMES[node.id]
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        left, right = _evaluate(node.left), _evaluate(node.right)
        if isinstance(node.op, ast.Pow) and abs(right) > 64:
            raise ExpressionError("exponent too large")
        if isinstance(node.op, ast.Pow) and left < 0 and not right.is_integer():
            raise ExpressionError("a negative number to a fractional power is not a real number")
        result = _BINARY[type(node.op)](left, right)
        if not isinstance(result, float):  # Python gives a complex number for some powers
            raise ExpressionError("the result is not a real number")
        if not math.isfinite(result):  # float * and + give inf instead of raising
            raise OverflowError
        return result
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_evaluate(node.operand))
    if isinstance(node, ast.Name):
        raise ExpressionError(f"unknown name {node.id!r} (known: {', '.join(sorted(_NAMES))})")
    raise ExpressionError(f"{type(node).__name__} is not allowed")


def parse_number(value: str | int | float) -> float:
    """Return the value of a number or of an arithmetic expression such as ``"-pi/36"``.

    Raises :class:`ExpressionError` for anything else (names other than pi/tau/e/deg, calls,
    attribute access, a result that is not finite).
    """
    if isinstance(value, bool):
        raise ExpressionError("a boolean is not a number")
    if isinstance(value, (int, float)):
        try:
            result = float(value)
        except OverflowError:  # an integer beyond the float range
            raise ExpressionError(f"{str(value)[:20]}... ({len(str(abs(value)))} digits) is beyond the "
                                  "range of a float") from None
    elif not isinstance(value, str):
        raise ExpressionError(f"expected a number or text, got {type(value).__name__}")
    else:
        text = str(value).strip()
        if not text:
            raise ExpressionError("empty expression")
        if len(text) > 200:
            raise ExpressionError("expression longer than 200 characters")
        try:
            tree = ast.parse(text, mode="eval")
        except (SyntaxError, ValueError, MemoryError, RecursionError) as exc:  # ValueError: a NUL byte
            raise ExpressionError(f"cannot parse {text!r} as arithmetic") from exc
        try:
            result = _evaluate(tree)
        except ZeroDivisionError as exc:
            raise ExpressionError(f"division by zero in {text!r}") from exc
        except OverflowError as exc:
            raise ExpressionError(f"overflow in {text!r}") from exc
        except RecursionError as exc:
            raise ExpressionError(f"{text!r} is nested too deeply") from exc
    if not math.isfinite(result):
        raise ExpressionError(f"{value!r} is not finite")
    return result
