"""Instructions per ``FactorGraphNet.train_batch`` (256 rows x 3 passes), float64 against
float32, counted by valgrind's callgrind: a measure that does not depend on what else
the machine runs (wall-clock timings need a quiet machine; this one does not).

The script compiles a two-function C shim over ``valgrind/callgrind.h`` (gcc and the
valgrind headers are needed), warms numba's cache outside valgrind with the host's CPU
name and features pinned (``NUMBA_CPU_NAME``/``NUMBA_CPU_FEATURES``, so that the process
under valgrind, which sees a slightly different CPU, loads the same machine code instead
of compiling its own), then runs itself under callgrind with collection switched on only
around the timed calls, and prints instructions per call for each shape and precision.
Instructions are not time (float32 vectors do twice the work per instruction, and memory
traffic is not counted), but the ratio is a load-independent view of the float32 path.

Run: ``python benchmarks/fg_instructions.py [--calls 3]``.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

SHAPES = {"3-64-64-1": (3, 1), "17-64-64-6": (17, 6)}
PRECISIONS = ("float64", "float32")
ROWS = 256

SHIM = r"""
#include <valgrind/callgrind.h>
void cg_start(void) { CALLGRIND_ZERO_STATS; CALLGRIND_TOGGLE_COLLECT; }
void cg_stop(const char *label) { CALLGRIND_TOGGLE_COLLECT; CALLGRIND_DUMP_STATS_AT(label); }
"""


def inner(calls: int, shim: str | None) -> None:
    """Train each shape and precision; with ``shim``, count ``calls`` calls of each."""
    import numpy as np

    from ba2c.fg import FactorGraphNet, default_layers

    library = ctypes.CDLL(shim) if shim else None
    rng = np.random.default_rng(0)
    for shape, (d_in, k) in SHAPES.items():
        X = rng.normal(size=(ROWS, d_in))
        Y = rng.normal(size=(ROWS, k))
        for precision in PRECISIONS:
            net = FactorGraphNet(
                d_in, default_layers(k, 0.4, (64, 64), 0.1), seed=1, precision=precision
            )
            net.train_batch(X, Y)  # compile or load, and allocate the workspace
            if library is None:
                continue
            library.cg_start()
            for _ in range(calls):
                net.train_batch(X, Y)
            library.cg_stop(f"{shape} {precision}".encode())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=3)
    parser.add_argument("--inner", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.inner is not None:
        inner(args.calls, args.inner or None)
        return
    from llvmlite import binding

    binding.initialize_native_target()
    env = {
        **os.environ,
        "NUMBA_CPU_NAME": binding.get_host_cpu_name(),
        "NUMBA_CPU_FEATURES": binding.get_host_cpu_features().flatten(),
        "OPENBLAS_NUM_THREADS": "1",
        "PYTHONHASHSEED": "0",
    }
    script = str(Path(__file__).resolve())
    with tempfile.TemporaryDirectory() as tmp:
        shim = Path(tmp) / "cgshim.so"
        source = Path(tmp) / "cgshim.c"
        source.write_text(SHIM)
        subprocess.run(["gcc", "-O1", "-shared", "-fPIC", "-o", shim, source], check=True)
        # warm numba's cache with the pinned CPU, outside valgrind
        subprocess.run([sys.executable, script, "--inner", ""], env=env, check=True)
        out = Path(tmp) / "callgrind.out"
        subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                "--collect-atstart=no",
                f"--callgrind-out-file={out}",
                sys.executable,
                script,
                "--calls",
                str(args.calls),
                "--inner",
                str(shim),
            ],
            env=env,
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        counts = {}
        for dump in Path(tmp).glob("callgrind.out*"):
            text = dump.read_text(errors="replace")
            label = re.search(r"^desc: Trigger: Client Request: (.+)$", text, re.M)
            total = re.search(r"^(?:summary|totals): (\d+)", text, re.M)
            if label and total:
                counts[label.group(1).strip()] = int(total.group(1)) / args.calls
    print(f"instructions per train_batch ({ROWS} rows x 3 passes), callgrind, {args.calls} calls")
    print(f"{'shape':<12}{'float64':>14}{'float32':>14}{'ratio 64/32':>13}")
    for shape in SHAPES:
        i64, i32 = counts.get(f"{shape} float64"), counts.get(f"{shape} float32")
        if i64 is None or i32 is None:
            print(f"{shape:<12} missing dumps: {sorted(counts)}")
            continue
        print(f"{shape:<12}{i64 / 1e6:13.1f}M{i32 / 1e6:13.1f}M{i64 / i32:13.2f}")


if __name__ == "__main__":
    main()
