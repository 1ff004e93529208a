"""A straight-line numba function compiled by LLVM without numba's typing: the same source, another front end.

The closed-loop plant's generated terms (r4pin/_generated/r4_tree_terms.py) are one function of about 3800
floating-point operations on array elements at constant indices, and nothing else. numba types and lowers such a
function operation by operation in Python, many times longer than LLVM then takes to compile it
(docs/performance.md has the figures). :func:`intrinsic` reads the function's source (its Python syntax tree),
checks that it is of that kind, and emits the same operations in the same order as LLVM IR (double precision,
numba's rounding of each operation; the fast-math flags given, as numba's ``fastmath`` puts them on every
floating-point instruction), inside a numba intrinsic that numba-compiled code calls like the function itself.
Under ``NUMBA_DISABLE_JIT`` the function runs as the Python it is.

The kind of function accepted (anything else is refused with the line it is on): a docstring, then
assignments ``name = expr``, ``name += expr`` and ``out[k] = expr`` (an argument's element at constant
indices), where ``expr`` is made of float and int constants, names assigned before, the arguments' elements
at constant indices (``p[3]``, ``cs[4, 1]``), ``+ - * /``, unary ``-`` and ``a if x < y else b`` (one
comparison ``< <= > >=``). The arguments are C-contiguous float64 arrays; a 2-D array's element [i, j] is
found through its row stride, read at the call.
"""

from __future__ import annotations

import ast
import inspect
import textwrap
from collections.abc import Callable

from llvmlite import ir
from numba import types
from numba.extending import intrinsic as _numba_intrinsic

from ..errors import InvalidInputError

__all__ = ["intrinsic", "StraightLineError"]

_DOUBLE = ir.DoubleType()
_I64 = ir.IntType(64)
_BINARY = {ast.Add: "fadd", ast.Sub: "fsub", ast.Mult: "fmul", ast.Div: "fdiv"}
_COMPARE = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">="}


class StraightLineError(InvalidInputError):
    """The function is not of the straight-line kind :func:`intrinsic` compiles."""


def _fail(node: ast.AST, what: str, name: str):
    raise StraightLineError(f"{name}, line {getattr(node, 'lineno', '?')}: {what}")


def _parse(function: Callable) -> tuple[str, list[str], list[ast.stmt]]:
    """(name, argument names, statements after the docstring) of ``function``'s source."""
    lines, start = inspect.getsourcelines(function)
    tree = ast.parse(textwrap.dedent("".join(lines)))
    ast.increment_lineno(tree, start - 1)  # the lines of the function's file
    definition = tree.body[0]
    if not isinstance(definition, ast.FunctionDef):
        raise StraightLineError(f"{function!r}: not a function definition")
    arguments = [a.arg for a in definition.args.args]
    body = list(definition.body)
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]
    return definition.name, arguments, body


def _dimensions(name: str, arguments: list[str], body: list[ast.stmt]) -> dict[str, int]:
    """Each argument's number of indices (1 or 2) as the source uses it; an argument used both ways is refused."""
    dims: dict[str, int] = {}
    for node in (n for statement in body for n in ast.walk(statement)):
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) and node.value.id in arguments:
            n = len(node.slice.elts) if isinstance(node.slice, ast.Tuple) else 1
            if n not in (1, 2):
                _fail(node, f"{node.value.id} indexed with {n} indices (1 or 2 accepted)", name)
            if dims.setdefault(node.value.id, n) != n:
                _fail(node, f"{node.value.id} indexed with {n} and with {dims[node.value.id]} indices", name)
    return dims


class _Emitter:
    """The LLVM IR of one function's statements, in order, into ``builder``."""

    def __init__(self, name, arguments, dims, builder, pointers, rows, flags):
        self.name, self.arguments, self.dims, self.builder = name, arguments, dims, builder
        self.pointers, self.rows, self.flags = pointers, rows, flags
        self.locals: dict[str, ir.Value] = {}

    def element(self, node: ast.Subscript):
        if not (isinstance(node.value, ast.Name) and node.value.id in self.pointers):
            _fail(node, "an element of something other than an argument", self.name)
        array = node.value.id
        indices = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        if not all(isinstance(i, ast.Constant) and type(i.value) is int and i.value >= 0 for i in indices):
            _fail(node, "an index that is not a non-negative integer constant", self.name)
        b = self.builder
        if len(indices) == 1:
            offset = ir.Constant(_I64, indices[0].value)
        else:
            offset = b.add(b.mul(ir.Constant(_I64, indices[0].value), self.rows[array]),
                           ir.Constant(_I64, indices[1].value))
        return b.gep(self.pointers[array], [offset], inbounds=True)

    def value(self, node: ast.expr) -> ir.Value:
        b = self.builder
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            return ir.Constant(_DOUBLE, float(node.value))
        if isinstance(node, ast.Name):
            if node.id not in self.locals:
                _fail(node, f"{node.id} read before it is assigned", self.name)
            return self.locals[node.id]
        if isinstance(node, ast.Subscript):
            return b.load(self.element(node), align=8)
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            left, right = self.value(node.left), self.value(node.right)  # Python's order: left first
            return getattr(b, _BINARY[type(node.op)])(left, right, flags=self.flags)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            # as numba negates a float: −0.0 − x (the signed zero kept)
            return b.fsub(ir.Constant(_DOUBLE, -0.0), self.value(node.operand), flags=self.flags)
        if isinstance(node, ast.IfExp):
            test = node.test
            if not (isinstance(test, ast.Compare) and len(test.ops) == 1 and type(test.ops[0]) in _COMPARE):
                _fail(node, "a conditional whose test is not one comparison < <= > >=", self.name)
            left, right = self.value(test.left), self.value(test.comparators[0])
            condition = b.fcmp_ordered(_COMPARE[type(test.ops[0])], left, right, flags=self.flags)
            return b.select(condition, self.value(node.body), self.value(node.orelse))
        _fail(node, f"{type(node).__name__} is not straight-line float arithmetic", self.name)

    def statement(self, node: ast.stmt) -> None:
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target = node.targets[0]
            if isinstance(target, ast.Name):
                if target.id in self.arguments:
                    _fail(node, f"assigns the argument {target.id}", self.name)
                self.locals[target.id] = self.value(node.value)
                return
            if isinstance(target, ast.Subscript):
                self.builder.store(self.value(node.value), self.element(target), align=8)
                return
        if isinstance(node, ast.AugAssign) and isinstance(node.target, ast.Name) and isinstance(node.op, ast.Add):
            name = node.target.id
            if name not in self.locals:
                _fail(node, f"{name} += before {name} is assigned", self.name)
            right = self.value(node.value)
            self.locals[name] = self.builder.fadd(self.locals[name], right, flags=self.flags)
            return
        _fail(node, f"{type(node).__name__} is not an assignment of the accepted kind", self.name)


def intrinsic(function: Callable, flags: tuple[str, ...] = ()) -> Callable:
    """A numba intrinsic doing what ``function`` (a straight-line function, see the module docstring; a numba
    dispatcher is read through its ``py_func``) does to its array arguments, compiled from its source by LLVM
    with ``flags`` on every floating-point instruction (e.g. ``("contract",)``, numba's ``fastmath={"contract"}``).
    Callable from numba-compiled code only, with C-contiguous float64 arrays. StraightLineError (at once) if
    the source is not of that kind."""
    function = getattr(function, "py_func", function)
    name, arguments, body = _parse(function)
    dims = _dimensions(name, arguments, body)
    symbol = f"r4pin_straight_line_{function.__module__.replace('.', '_')}_{name}"
    flags = tuple(flags)

    def define(module: ir.Module) -> ir.Function:
        existing = module.globals.get(symbol)
        if existing is not None:
            return existing
        two_d = [a for a in arguments if dims.get(a) == 2]
        signature = ir.FunctionType(ir.VoidType(), [_DOUBLE.as_pointer()] * len(arguments) + [_I64] * len(two_d))
        fn = ir.Function(module, signature, name=symbol)
        fn.linkage = "internal"
        fn.attributes.add("nounwind")
        pointers = dict(zip(arguments, fn.args[:len(arguments)], strict=True))
        rows = dict(zip(two_d, fn.args[len(arguments):], strict=True))
        builder = ir.IRBuilder(fn.append_basic_block("entry"))
        emitter = _Emitter(name, arguments, dims, builder, pointers, rows, flags)
        for statement in body:
            emitter.statement(statement)
        builder.ret_void()
        return fn

    define(ir.Module())  # the source checked now, not at a first call from compiled code

    def typer(typingctx, *args):
        if len(args) != len(arguments):
            return None
        for a, arg in zip(arguments, args, strict=True):
            ndim = dims.get(a, 1)
            if not (isinstance(arg, types.Array) and arg.dtype == types.float64 and arg.layout == "C"
                    and arg.ndim == ndim):
                return None
        signature = types.void(*args)

        def codegen(context, builder, sig, values):
            arrays = [context.make_array(t)(context, builder, v) for t, v in zip(sig.args, values, strict=True)]
            data = [arr.data for arr in arrays]
            row_strides = [builder.sdiv(builder.extract_value(arr.strides, 0), ir.Constant(_I64, 8))
                           for a, arr in zip(arguments, arrays, strict=True) if dims.get(a) == 2]
            builder.call(define(builder.module), data + row_strides)
            return context.get_dummy_value()

        return signature, codegen

    parameters = [inspect.Parameter("typingctx", inspect.Parameter.POSITIONAL_ONLY)]
    parameters += [inspect.Parameter(a, inspect.Parameter.POSITIONAL_OR_KEYWORD) for a in arguments]

    def typer_of_arguments(typingctx, *args):
        return typer(typingctx, *args)

    typer_of_arguments.__signature__ = inspect.Signature(parameters)
    typer_of_arguments.__name__ = f"{name}_straight_line"
    return _numba_intrinsic(typer_of_arguments)
