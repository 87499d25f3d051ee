"""Each compiled library calls its own copies of the functions linked into it.

Why: numba compiles every jitted function into a library of its own, and links the
optimised LLVM IR of a function's callees into the caller's module as ``linkonce_odr``
copies, which promises LLVM that all copies of a symbol are interchangeable. Here they are
not bitwise: the caller's module is optimised again, and under the ``reassoc`` and
``contract`` flags of :data:`~ba2c.fg.options.JIT_VECTOR` a second optimisation may order
the same sum differently (the bias sweep's ``q + (tau - old)`` became ``(q - old) + tau``
in one copy and ``(tau - old) + q`` in the other). In the object code the copies are weak
symbols, and the JIT resolves a call to the first definition loaded in the process:

- a process that compiles the training kernel compiles or loads its callees first, so the
  kernel calls the callees' own libraries;
- a process that loads the kernel from the on-disk cache alone (a fresh Ray worker, any
  run after the first) calls the copies inside the kernel's object;
- a process that called one of the callees directly before (a unit test) calls that one.

The same training then differed in the last bit between such processes (a grid run on Ray
and the same run locally after other tests). Giving the copies ``internal`` linkage once
the caller's module is optimised (the machine code stays the same) binds every call to the
caller's own copy, whatever else was compiled or loaded before.

Imported by :mod:`ba2c.fg.options`, so it applies before the first kernel compiles. It
applies only to libraries that define a function of this package (numba mangles a
function's module path into its symbol: ``_ZN4ba2c...``); other numba code in the process
compiles as numba would compile it. Objects cached before this rule keep weak symbols:
clear the cache once (``find src -name '*.nb[ic]' -delete``;
``tests/fg/test_linkage.py`` fails on such a cache).
"""

from __future__ import annotations

from llvmlite import binding as ll
from numba.core.codegen import CPUCodeLibrary

#: The mangled form of this package's module path in numba's symbol names.
_PACKAGE_SYMBOL = "N4ba2c"

_optimize_final_module = getattr(CPUCodeLibrary, "_optimize_final_module", None)
if _optimize_final_module is None:  # pragma: no cover - a numba without the hook
    import numba

    raise ImportError(
        f"ba2c.fg needs numba's CPUCodeLibrary._optimize_final_module (numba 0.60-0.68 "
        f"have it; this is numba {numba.__version__}) so that compiled results do not "
        "depend on the cache: install numba>=0.60,<0.69"
    )


def defines_package_function(module: ll.ModuleRef) -> bool:
    """Whether ``module`` defines (not only declares) a function of this package."""
    return any(
        not function.is_declaration and _PACKAGE_SYMBOL in function.name
        for function in module.functions
    )


def bind_linked_copies_locally(module: ll.ModuleRef) -> None:
    """Give the ``linkonce_odr`` function definitions of ``module`` (copies of other
    libraries' functions, numba's shared helpers) ``internal`` linkage."""
    for function in module.functions:
        if not function.is_declaration and function.linkage == ll.Linkage.linkonce_odr:
            function.linkage = ll.Linkage.internal


def _optimize_then_bind_locally(self: CPUCodeLibrary) -> None:
    _optimize_final_module(self)
    if defines_package_function(self._final_module):
        bind_linked_copies_locally(self._final_module)


_optimize_then_bind_locally.__doc__ = _optimize_final_module.__doc__
CPUCodeLibrary._optimize_final_module = _optimize_then_bind_locally
