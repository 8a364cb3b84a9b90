"""Pre- and post-conditions on any node, in a small expression language over blackboard keys.

Every node accepts, beside ``name``, the keys of :data:`CONDITIONS` (BehaviorTree.CPP's
``_failureIf``, ``_successIf``, ``_skipIf``, ``_while``, ``_onSuccess``, ``_onFailure``)::

    - push: {direction: [0, 1], skip_if: "pushed_m >= 0.04", on_success: "pushes = pushes + 1"}

- ``failure_if`` / ``success_if``: checked when the node is about to start (not while it runs):
  when true, the node returns FAILURE / SUCCESS at once without being ticked;
- ``skip_if``: the same, and the node is *skipped*: its parent goes on as if it were not there
  (py_trees has no SKIPPED status: under a selector it reads as FAILURE, so the selector tries
  its next child, anywhere else as SUCCESS);
- ``while``: checked before every tick: false when the node is about to start, it is skipped;
  false while it runs, it is halted (its ``terminate`` runs) and returns FAILURE;
- ``on_success`` / ``on_failure``: a script run when the node returns SUCCESS / FAILURE.

An *expression* is Python's syntax for comparisons (``==``, ``!=``, ``<``, ``<=``, ``>``,
``>=``, chained), ``and``, ``or``, ``not``, ``+ - * / %``, parentheses, numbers, quoted strings,
``true``/``false``/``null`` (or ``True``/``False``/``None``), and names: a name is a blackboard
key (a key with a ``/`` namespace cannot be named). A *script* is one or more assignments
``key = expression`` (or ``:=``) separated by ``;``. Both are parsed with :mod:`ast` and
evaluated by this module over a fixed set of node types: nothing is ever passed to ``eval``,
no attribute, call, subscript, import or lambda parses, and a text longer than
:data:`MAX_EXPRESSION_CHARS` is refused. The loader parses every condition (a syntax error
is a ``file:line:col`` error), checks the keys it reads like any reference and counts the keys
a script assigns as written.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

#: The condition keys every node accepts, with what each one holds.
CONDITIONS = {
    "failure_if": "expression", "success_if": "expression", "skip_if": "expression",
    "while": "expression", "on_success": "script", "on_failure": "script",
}
#: The longest condition text, in characters.
MAX_EXPRESSION_CHARS = 500

_BINARY: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.Mod: operator.mod,
}
_COMPARE: dict[type, Callable[[Any, Any], bool]] = {
    ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt, ast.LtE: operator.le,
    ast.Gt: operator.gt, ast.GtE: operator.ge,
}
_CONSTANTS = {"true": True, "false": False, "null": None, "True": True, "False": False,
              "None": None}


class ConditionError(ValueError):
    """A condition that does not parse, or fails when evaluated (one line)."""


@dataclass(frozen=True)
class Expression:
    """A parsed expression: :attr:`reads` the keys it names; :meth:`evaluate` its value."""

    text: str
    tree: ast.expr
    reads: tuple[str, ...]

    def evaluate(self, values: Mapping[str, Any]) -> Any:
        """The expression's value with ``values`` for the blackboard keys.

        Raises:
            ConditionError: a key that is not set, or an operation on values that do not take
                it (``"a" < 1``, a division by zero).
        """
        return _value(self.tree, values, self.text)

    def holds(self, values: Mapping[str, Any]) -> bool:
        """Whether the expression is true (Python's truth of its value)."""
        return bool(self.evaluate(values))


@dataclass(frozen=True)
class Script:
    """Parsed assignments: :attr:`writes` the keys assigned, in order."""

    text: str
    assignments: tuple[tuple[str, Expression], ...]

    @property
    def writes(self) -> tuple[str, ...]:
        return tuple(key for key, _ in self.assignments)

    @property
    def reads(self) -> tuple[str, ...]:
        return tuple(k for _, e in self.assignments for k in e.reads)

    def run(self, values: Mapping[str, Any], write: Callable[[str, Any], None]) -> None:
        """Evaluate each assignment in order (a later one sees an earlier one's value)."""
        local = dict(values)
        for key, expression in self.assignments:
            local[key] = expression.evaluate(local)
            write(key, local[key])


def _names(tree: ast.AST) -> tuple[str, ...]:
    seen: dict[str, None] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and node.id not in _CONSTANTS:
            seen[node.id] = None
    return tuple(seen)


def _check(node: ast.AST, text: str) -> None:
    """Refuse every node type the language does not have."""
    allowed = (ast.Expression, ast.BoolOp, ast.And, ast.Or, ast.UnaryOp, ast.Not, ast.USub,
               ast.UAdd, ast.BinOp, ast.Compare, ast.Name, ast.Load, ast.Constant,
               *_BINARY, *_COMPARE)
    for child in ast.walk(node):
        if not isinstance(child, allowed):
            raise ConditionError(f"'{text}': {type(child).__name__.lower()} is not part of the "
                                 f"condition language (comparisons, and/or/not, + - * / %, "
                                 f"blackboard keys and constants)")
        if isinstance(child, ast.Constant) and not isinstance(
                child.value, (int, float, str, bool, type(None))):
            raise ConditionError(f"'{text}': {child.value!r} is not a number, string, "
                                 f"true/false or null")


def _parse(text: Any, mode: str) -> ast.AST:
    if not isinstance(text, str):
        raise ConditionError(f"a condition is a string, got {type(text).__name__}")
    if len(text) > MAX_EXPRESSION_CHARS:
        raise ConditionError(f"a condition holds at most {MAX_EXPRESSION_CHARS} characters, "
                             f"got {len(text)}")
    try:
        return ast.parse(text.strip(), mode=mode)
    except SyntaxError as error:
        raise ConditionError(f"'{text}': syntax error: {error.msg}") from None
    except (ValueError, RecursionError, MemoryError):
        raise ConditionError(f"'{text}': cannot be parsed") from None


def parse_expression(text: Any) -> Expression:
    """Parse an expression (see the module docstring).

    Raises:
        ConditionError: a syntax error, or a construct the language does not have.
    """
    tree = _parse(text, "eval")
    _check(tree, text)
    return Expression(text, tree.body, _names(tree))


def parse_script(text: Any) -> Script:
    """Parse a script: ``key = expression`` assignments separated by ``;``.

    Raises:
        ConditionError: a syntax error, or a statement that is not one assignment to a key.
    """
    tree = _parse(text.replace(":=", "=") if isinstance(text, str) else text, "exec")
    assignments = []
    for statement in tree.body:
        if not (isinstance(statement, ast.Assign) and len(statement.targets) == 1
                and isinstance(statement.targets[0], ast.Name)):
            raise ConditionError(f"'{text}': a script is 'key = expression' assignments "
                                 f"separated by ';'")
        key = statement.targets[0].id
        if key in _CONSTANTS:
            raise ConditionError(f"'{text}': '{key}' is a constant, not a blackboard key")
        wrapped = ast.Expression(statement.value)
        _check(wrapped, text)
        assignments.append((key, Expression(ast.unparse(statement.value), statement.value,
                                            _names(wrapped))))
    if not assignments:
        raise ConditionError(f"'{text}': an empty script")
    return Script(text, tuple(assignments))


def parse_condition(key: str, text: Any) -> Expression | Script:
    """Parse the value of condition ``key`` (:data:`CONDITIONS`) as what it holds."""
    return parse_script(text) if CONDITIONS[key] == "script" else parse_expression(text)


def _value(node: ast.AST, values: Mapping[str, Any], text: str) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        if node.id in _CONSTANTS:
            return _CONSTANTS[node.id]
        if node.id not in values:
            raise ConditionError(f"'{text}': blackboard key '{node.id}' is not set")
        return values[node.id]
    if isinstance(node, ast.BoolOp):
        result: Any = isinstance(node.op, ast.And)
        for operand in node.values:
            result = _value(operand, values, text)
            if isinstance(node.op, ast.And) != bool(result):
                return result
        return result
    if isinstance(node, ast.UnaryOp):
        operand = _value(node.operand, values, text)
        if isinstance(node.op, ast.Not):
            return not operand
        return _apply(operator.neg if isinstance(node.op, ast.USub) else operator.pos,
                      text, operand)
    if isinstance(node, ast.BinOp):
        return _apply(_BINARY[type(node.op)], text, _value(node.left, values, text),
                      _value(node.right, values, text))
    if isinstance(node, ast.Compare):
        left = _value(node.left, values, text)
        for op, right_node in zip(node.ops, node.comparators, strict=True):
            right = _value(right_node, values, text)
            if not _apply(_COMPARE[type(op)], text, left, right):
                return False
            left = right
        return True
    raise ConditionError(f"'{text}': cannot evaluate {type(node).__name__}")


#: The longest string a condition may build (``"a" * 10**9`` is refused before it is built).
MAX_STRING_CHARS = 10_000


def _apply(function: Callable[..., Any], text: str, *operands: Any) -> Any:
    if function is operator.mul and any(isinstance(o, str) for o in operands):
        count = next((o for o in operands if isinstance(o, int)), 1)
        size = sum(len(o) for o in operands if isinstance(o, str))
        if size * max(int(count), 0) > MAX_STRING_CHARS:
            raise ConditionError(f"'{text}': the value is longer than {MAX_STRING_CHARS:,} "
                                 f"characters")
    try:
        result = function(*operands)
    except (TypeError, ZeroDivisionError, OverflowError) as error:
        shown = ", ".join(repr(o)[:40] for o in operands)
        raise ConditionError(f"'{text}': {error} ({shown})") from None
    if isinstance(result, float) and not math.isfinite(result):
        raise ConditionError(f"'{text}': the value is not finite")
    if isinstance(result, str) and len(result) > MAX_STRING_CHARS:
        raise ConditionError(f"'{text}': the value is longer than {MAX_STRING_CHARS:,} "
                             f"characters")
    return result
