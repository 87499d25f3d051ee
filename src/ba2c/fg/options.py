"""Compile options and constants shared by every compiled module of ``ba2c.fg``.

One place for them, so that no module compiles with other flags or constants by accident
(docs/algorithm.md §1.10, compilation rules):

- never ``fastmath=True``: it assumes no NaN/inf and deletes the non-finite handling of the
  messages; only named flags are used;
- ``error_model='numpy'``: the flat message has infinite variance and the formulas rely on
  ``1/0 = inf`` instead of raising;
- ``cache=True``: processes do not pay the compile time again (clear the cache after
  editing a kernel source: ``find src -name '*.nb[ic]' -delete``);
- every compiled function calls its own copies of its callees (:mod:`.linkage`, applied
  on import of this module), so that results do not depend on what else the process
  compiled or loaded from the cache before.
"""

from __future__ import annotations

import math

from . import linkage as _linkage  # noqa: F401  (applies its rule on import)

#: Precision floor of docs/algorithm.md §1.10 (linear-layer input messages, LeakyReLU backward
#: messages).
MIN_PRECISION = 1e-8

INV_SQRT_2 = 0.7071067811865476
INV_SQRT_2PI = 0.3989422804014327
HALF_INV_SQRT_2PI = 0.19947114020071635
INV_2PI = 0.15915494309189535
INF = math.inf
NAN = math.nan

#: Plain compiled functions (the factors' scalar forms, small kernels).
JIT = {"cache": True, "error_model": "numpy", "nogil": True}
#: Small per-element helpers inlined into their callers at numba-IR level: a call with many
#: array arguments costs more than the arithmetic it performs.
JIT_INLINE = {**JIT, "inline": "always"}
#: The linear-factor loops: reassociation lets LLVM vectorise their sums, ``contract``
#: fuses multiply-adds; ``nsz`` and ``arcp`` are harmless here.
JIT_VECTOR = {**JIT, "fastmath": {"reassoc", "contract", "nsz", "arcp"}}
JIT_VECTOR_INLINE = {**JIT_VECTOR, "inline": "always"}
#: Loops over the branch-free math of :mod:`ba2c.fg.vecmath` (LeakyReLU layers,
#: prediction): only ``contract``; its rounding tricks must not be reassociated.
JIT_CONTRACT = {**JIT, "fastmath": {"contract"}}
JIT_CONTRACT_INLINE = {**JIT_CONTRACT, "inline": "always"}
#: The math helpers themselves: inlined, no flags of their own (the caller's apply).
JIT_MATH = {**JIT_INLINE}
#: For kernels that allocate nothing: no reference counting of array views (functions they
#: call inherit it), which otherwise costs two atomic operations per view.
JIT_NO_REFCOUNT = {**JIT, "_nrt": False}
