"""Linear factor ``out_j = sum_k in_k W_kj + b_j`` (docs/algorithm.md §1.5).

- :mod:`.scalar`: the scalar form of the messages of one product term (the tested
  reference, checked against Gaussian conditioning in ``tests/fg/test_linear.py``).
- :mod:`.layer`: the forward and backward sweeps of a whole layer for one example, the
  loops the training kernel runs (checked against :mod:`.scalar`), and the named tuples
  of views they take.
"""

from .layer import (
    Block,
    Columns,
    Inputs,
    Outputs,
    backward_bias,
    backward_first,
    backward_later,
    backward_later_transposed,
    cavity_moments,
    forward_first,
    forward_later,
    forward_later_transposed,
    marginal_variances,
)
from .scalar import exact_input_message, product_term_messages

__all__ = [
    "Block",
    "Columns",
    "Inputs",
    "Outputs",
    "backward_bias",
    "backward_first",
    "backward_later",
    "backward_later_transposed",
    "cavity_moments",
    "exact_input_message",
    "forward_first",
    "forward_later",
    "forward_later_transposed",
    "marginal_variances",
    "product_term_messages",
]
