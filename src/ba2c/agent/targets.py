"""Pure functions of one BA2C update (docs/algorithm.md §2.3-§2.6: steps 1, 4, 5, 7).

No state, no randomness: each maps arrays to arrays so it can be tested against
hand-computed numbers.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

#: Lower bound of the pseudo-target std (docs/algorithm.md §2.6).
MIN_TARGET_STD = 0.01


def learning_rate(alpha: float, decay: float, step: int, floor_fraction: float) -> float:
    """``alpha_t = max(alpha * decay^t, floor_fraction * alpha)`` (docs/algorithm.md §2.3, §5.2)."""
    return max(alpha * decay**step, floor_fraction * alpha)


def td_targets(
    rewards: np.ndarray,
    next_value_mean: np.ndarray,
    next_value_std: np.ndarray,
    terminated: np.ndarray,
    gamma: float | np.ndarray,
    bootstrap_on_terminal: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """TD target mean ``r + gamma * m V(s')`` and std ``gamma * s V(s')``
    (docs/algorithm.md §2.4); ``gamma`` may be one discount per transition (``gamma^m`` of
    an ``m``-step reward).

    Unless ``bootstrap_on_terminal`` (the reference, R-3), a terminated transition does not
    bootstrap: its target is the reward alone, with no value uncertainty. Truncated
    transitions always bootstrap.
    """
    keep = np.ones_like(rewards) if bootstrap_on_terminal else 1.0 - terminated.astype(float)
    return rewards + gamma * keep * next_value_mean, gamma * keep * next_value_std


def advantages(
    td_mean: np.ndarray, td_std: np.ndarray, value_mean: np.ndarray, value_std: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Advantage mean ``T - m V(s)`` and std ``sqrt(std_T^2 + s V(s)^2)``."""
    return td_mean - value_mean, np.sqrt(td_std**2 + value_std**2)


def advantage_scale(advantage_mean: np.ndarray, max_scale: float) -> float:
    """``c = min(1 / (std(A) + 1e-8), max_scale)`` with the sample std (n - 1)
    (docs/algorithm.md §2.4); the caller multiplies the advantage's mean and std by it."""
    return float(min(1.0 / (np.std(advantage_mean, ddof=1) + 1e-8), max_scale))


def pseudo_targets(
    action: np.ndarray,
    mean: np.ndarray,
    std: np.ndarray,
    exploration_std: np.ndarray,
    advantage_mean: np.ndarray,
    advantage_std: np.ndarray,
    *,
    lr: float,
    kappa: float,
    action_clip: float,
    low: np.ndarray,
    high: np.ndarray,
    variant: Literal["reference", "paper"] = "reference",
    base: np.ndarray | None = None,
    std_base: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pseudo targets of the actor per action dimension (docs/algorithm.md §2.6).

    The six arrays of the batch are positional; the step's settings are named.

    Args:
        action: taken actions ``a`` (n, m).
        mean: the action means ``mu`` the actions were sampled around (n, m).
        std: the actor's std ``s`` (beta included) (n, m).
        exploration_std: ``S = expansion * s`` (n, m).
        advantage_mean, advantage_std: the (normalised) advantage per example (n,).
        lr: ``alpha_t``.
        low, high: action bounds (m,).
        variant: 'reference' — ``f = (a - mu) / S^2``, mean ``mu + lr A f``, std
            ``S + lr A_std f``; 'paper' (eqs. 11-13, R-4) — ``f = (a - mu) / (2 s^2)``,
            mean ``mu + lr A f``, variance ``s^2 + lr^2 A_std^2 f^2``.
        base: the mean the step is taken from (default ``mean``): with n-step targets the
            actor's current mean at the state, which has moved since the action was drawn
            (option ``pseudo_target_base``, docs/algorithm.md §2.11).
        std_base: what the reference form's target std starts from (default
            ``exploration_std``): the undecayed ``expansion * s`` when the option
            ``expansion_decay`` narrows the sampling only (docs/algorithm.md §2.11).

    Returns:
        ``(target_mean, target_std, unclipped_target_mean)``. The std is clipped to
        ``[0.01, max(|low|, |high|)]``; the mean to ``mu +- kappa S`` and then to
        ``action_clip * [low, high]``.
    """
    a_mean = advantage_mean[:, None]
    a_std = advantage_std[:, None]
    deviation = action - mean
    start = mean if base is None else base
    if variant == "reference":
        f = deviation / exploration_std**2
        target_mean = start + lr * a_mean * f
        target_std = (exploration_std if std_base is None else std_base) + lr * a_std * f
    elif variant == "paper":
        f = deviation / (2.0 * std**2)
        target_mean = start + lr * a_mean * f
        target_std = np.sqrt(std**2 + lr**2 * a_std**2 * f**2)
    else:
        raise ValueError(f"pseudo_target variant {variant!r}: expected 'reference' or 'paper'")
    bound = np.maximum(np.abs(low), np.abs(high))
    target_std = np.clip(target_std, MIN_TARGET_STD, bound)
    unclipped = target_mean
    target_mean = np.clip(
        target_mean, start - kappa * exploration_std, start + kappa * exploration_std
    )
    target_mean = np.clip(target_mean, action_clip * low, action_clip * high)
    return target_mean, target_std, unclipped
