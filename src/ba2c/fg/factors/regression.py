"""Gaussian regression factor (docs/algorithm.md §1.7).

The likelihood of output ``j`` is ``N(y_j; out_j, beta^2 + s_j^2)`` where ``y_j, s_j`` are the
target mean and the target's own std: targets carry their own uncertainty. Its message to the
output variable is therefore the Gaussian with mean ``y_j`` and that variance.
"""

from __future__ import annotations

from numba import njit

from ..options import JIT


@njit(**JIT)
def regression_message(target: float, target_std: float, beta2: float) -> tuple[float, float]:
    """Message to the network output: ``N(target, beta2 + target_std^2)`` as ``(tau, rho)``."""
    rho = 1.0 / (beta2 + target_std * target_std)
    return target * rho, rho
