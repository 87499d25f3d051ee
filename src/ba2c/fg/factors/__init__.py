"""One package per factor of the FG-BNN, each with its scalar form (``scalar``, the tested
reference) beside the vectorised layer the kernels run (``layer``).

- :mod:`.linear`      Linear (weights and bias) factor: forward and backward sweeps.
- :mod:`.leaky_relu`  LeakyReLU factor: prediction, forward and backward messages
  (docs/algorithm.md §1.6).
- :mod:`.regression`  Gaussian regression likelihood: the message to the output.
"""
