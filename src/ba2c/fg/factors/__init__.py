"""One module per factor of the FG-BNN: its messages, each a small documented function.

- :mod:`.linear`      Linear (weights and bias) factor: forward and backward sweeps for one example.
- :mod:`.leaky_relu`  LeakyReLU factor: prediction, forward and backward messages (spec §1).
- :mod:`.regression`  Gaussian regression likelihood: the message to the output.
"""
