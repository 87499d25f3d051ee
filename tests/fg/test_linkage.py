"""Training and prediction give the same bits in every process, whatever was compiled or
loaded from numba's on-disk cache before (:mod:`ba2c.fg.linkage`): a process that compiles
the kernels and one that only loads them from the cache (a fresh Ray worker, or a test
session after the first) agree exactly."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from llvmlite import binding as ll

import ba2c

#: Trains two BA2C-shaped nets (the kernel's sweeps, among them the reassociated bias
#: update that first showed the difference) and prints a digest of their predictions.
TRAIN = """
import hashlib
import numpy as np
from ba2c.fg import FactorGraphNet, default_layers
rng = np.random.default_rng(0)
digest = hashlib.sha1()
for k in (1, 2):
    net = FactorGraphNet(3, default_layers(out_dim=k), seed=k)
    for _ in range(10):
        X = rng.normal(size=(64, 3))
        Y = np.repeat(np.sin(X[:, :1]) + X[:, 1:2] * X[:, 2:3], k, axis=1)
        net.train_batch(X, Y)
    mean, std = net.predict(rng.normal(size=(256, 3)))
    digest.update(mean.tobytes() + std.tobytes())
print(digest.hexdigest())
"""


def _train_in_new_process(cache_dir: Path) -> str:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    src = str(Path(ba2c.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([src, *filter(None, [env.get("PYTHONPATH")])])
    done = subprocess.run(
        [sys.executable, "-c", TRAIN], capture_output=True, text=True, env=env, check=True
    )
    return done.stdout.strip()


@pytest.mark.slow
def test_a_process_that_compiles_and_one_that_loads_the_cache_agree_bitwise(tmp_path):
    compiled = _train_in_new_process(tmp_path)  # empty cache: compiles, then stores
    assert any(tmp_path.rglob("*.nbc"))
    loaded = _train_in_new_process(tmp_path)  # the same kernels from the cache alone
    assert loaded == compiled


def test_the_training_kernel_binds_its_copies_of_callees_locally():
    from ba2c.fg import FactorGraphNet, default_layers
    from ba2c.fg.kernels import train_batch_kernel

    rng = np.random.default_rng(0)
    X = rng.normal(size=(8, 3))
    FactorGraphNet(3, default_layers(), seed=0).train_batch(X, X[:, :1])
    own, copies = {}, {}
    for signature in train_batch_kernel.signatures:
        module = train_batch_kernel.overloads[signature].library._get_module_for_linking()
        for function in module.functions:
            if not function.is_declaration:
                into = own if "train_batch_kernel" in function.name else copies
                into[function.name] = function.linkage
    assert own, "the kernel itself is in its module"
    assert any("_backward_example" in name for name in copies), "a copy of the backward sweep"
    # Weak copies would be resolved to whichever definition the process loaded first
    # (an object cached before this rule has them: clear the cache).
    assert {linkage for linkage in copies.values()} == {ll.Linkage.internal}, copies


def test_the_rule_applies_only_to_libraries_of_the_package():
    from numba import njit

    from ba2c.fg import FactorGraphNet, default_layers
    from ba2c.fg.kernels import train_batch_kernel
    from ba2c.fg.linkage import defines_package_function

    X = np.random.default_rng(0).normal(size=(8, 3))
    FactorGraphNet(3, default_layers(), seed=0).train_batch(X, X[:, :1])  # compiled

    @njit
    def sum_of_squares(x, y):
        return x * x + y * y

    assert sum_of_squares(3.0, 4.0) == 25.0
    (signature,) = sum_of_squares.signatures
    outside = sum_of_squares.overloads[signature].library._get_module_for_linking()
    assert not defines_package_function(outside)  # numba code of a user: left as it is
    kernel = train_batch_kernel.overloads[train_batch_kernel.signatures[0]].library
    assert defines_package_function(kernel._get_module_for_linking())
