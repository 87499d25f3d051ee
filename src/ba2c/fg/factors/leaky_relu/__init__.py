"""LeakyReLU factor ``y = z if z >= 0 else alpha * z`` (docs/algorithm.md §1.6).

- :mod:`.scalar`: the scalar form, one message at a time, as the formulas read; the
  tested reference (golden table, numerical integration).
- :mod:`.layer`: the same messages for a whole layer of units, branch-free so that LLVM
  vectorises them; what the training kernel and prediction run. Tested against
  :mod:`.scalar`.
"""

from .layer import (
    Units,
    backward_messages,
    backward_messages_floored,
    check_layer_arguments,
    forward_messages,
    predict_moments_vectorised,
)
from .scalar import (
    BWD_CLAMPED,
    BWD_FLAT_NONFINITE,
    BWD_FLAT_WEAK_NEGATIVE,
    BWD_NORMAL,
    FWD_FALLBACK_NAN,
    FWD_FALLBACK_NORMALISER,
    FWD_FALLBACK_PRECISION,
    FWD_FLAT_BACKWARD,
    FWD_TILTED,
    MIN_NORMALISER,
    WEAK_BACKWARD_PRECISION,
    backward_message,
    forward_message,
    predict_message,
    predict_moments,
    relu_moments,
    truncated_block,
)

__all__ = [
    "BWD_CLAMPED",
    "BWD_FLAT_NONFINITE",
    "BWD_FLAT_WEAK_NEGATIVE",
    "BWD_NORMAL",
    "FWD_FALLBACK_NAN",
    "FWD_FALLBACK_NORMALISER",
    "FWD_FALLBACK_PRECISION",
    "FWD_FLAT_BACKWARD",
    "FWD_TILTED",
    "MIN_NORMALISER",
    "WEAK_BACKWARD_PRECISION",
    "Units",
    "backward_message",
    "backward_messages",
    "backward_messages_floored",
    "check_layer_arguments",
    "forward_message",
    "forward_messages",
    "predict_message",
    "predict_moments",
    "predict_moments_vectorised",
    "relu_moments",
    "truncated_block",
]
