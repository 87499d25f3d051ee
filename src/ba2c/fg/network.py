"""``FactorGraphNet``: a Bayesian neural network as a factor graph, trained by sequential
expectation propagation (docs/algorithm.md §1).

Every weight and bias is a Gaussian latent variable with a mean-field posterior.
:meth:`FactorGraphNet.train_batch` runs sequential EP over one batch and folds the batch's
message into the posterior, which is kept as a running natural-parameter sum
``prior * prod_b M_b`` (O(params) memory, no limit on the number of batches).
:meth:`FactorGraphNet.predict` propagates moments through the posterior marginals.
"""

from __future__ import annotations

import io
import itertools
import json
import math
import os
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..files import write_atomically
from .gradient import input_gradient
from .kernels import (
    HEALTH_BAD_MESSAGE,
    HEALTH_OK,
    Layout,
    Messages,
    Scratch,
    allocate_workspace,
    kernel_order,
    marginals_for,
    stats_to_counts,
    train_batch_kernel,
    transposed_layers,
)
from .layers import (
    Layer,
    LeakyReLU,
    Linear,
    Regression,
    default_layers,
    layer_from_dict,
    layer_to_dict,
)
from .prediction import (
    MAX_REUSED_ROWS,
    LayerMoments,
    PredictionBuffers,
    layer_moments,
    propagate,
)

#: Constants of the later-layer prior variance (docs/algorithm.md §1.3).
PRIOR_A = 0.44958619556324186
PRIOR_B = 0.8040586726631379
#: Prior variance of every bias (docs/algorithm.md §1.3).
BIAS_PRIOR_VAR = 0.5
#: Prior variance scale of a layer that sees plain (not rectified) inputs: ``1.5 / d_in``.
FIRST_LAYER_VAR_SCALE = 1.5

FILE_FORMAT = "ba2c.fg.FactorGraphNet"
FILE_VERSION = 1


class CorruptModelFileError(ValueError):
    """A save file that is truncated, damaged, or not an FG-BNN file of this version."""


class NumericalHealthError(ArithmeticError):
    """Training produced a non-finite message or a non-positive precision; the posterior
    was left as it was before the batch. ``details`` holds where and what."""

    def __init__(self, message: str, details: dict[str, Any]) -> None:
        super().__init__(message)
        self.details = details


@dataclass
class BatchResult:
    """What :meth:`FactorGraphNet.train_batch` returns: the batch's message and diagnostics.

    ``message_tau/message_rho`` (P,) are the product of the batch's per-example messages of
    the final pass, without the prior; ``pass_tau/pass_rho`` (num_iterations, P) the
    marginals after each pass. Use :meth:`FactorGraphNet.unflatten` to split a flat vector
    into per-layer weights and biases. ``counts`` tallies the LeakyReLU branches and the
    precision floors of docs/algorithm.md §1.10 taken during the batch.
    """

    message_tau: np.ndarray
    message_rho: np.ndarray
    pass_tau: np.ndarray
    pass_rho: np.ndarray
    counts: dict[str, int] = field(default_factory=dict)
    skipped: bool = False
    """True if the batch was dropped for numerical health (``on_numerical_error='skip'``)."""
    problem: str | None = None
    """What went wrong in a skipped batch."""


class FactorGraphNet:
    """Factor-graph Bayesian neural network trained by sequential EP (docs/algorithm.md §1).

    Args:
        in_dim: number of input features.
        layers: ``Linear`` layers, each optionally followed by one ``LeakyReLU``, ending in
            one ``Regression``. Defaults to the BA2C shape ``64-64-1`` with beta 0.05.
        seed: seeds the prior means (symmetry breaking) and the per-batch example orders.

    Example:
        >>> net = FactorGraphNet(3, [Linear(64), LeakyReLU(0.1), Linear(64), LeakyReLU(0.1),
        ...                          Linear(1), Regression(beta=0.05)], seed=0)
        >>> mean, std = net.predict(np.zeros((5, 3)))
    """

    def __init__(self, in_dim: int, layers: Sequence[Layer] | None = None, seed: int = 0) -> None:
        if not is_positive_int(in_dim):
            raise ValueError(f"in_dim={in_dim!r}: the input size must be a positive int")
        if layers is None:
            layers = default_layers()
        self.in_dim = int(in_dim)
        self.layers: list[Layer] = list(layers)
        self.seed = seed
        self._parse_architecture()
        self.rng = np.random.default_rng(seed)
        self._prior_tau, self._prior_rho = self._initial_prior()
        self._prediction_moments: list[LayerMoments] | None = None
        self._prediction_buffers: PredictionBuffers | None = None
        self._post_tau = self._prior_tau.copy()
        self._post_rho = self._prior_rho.copy()
        self.num_batches_trained = 0
        self._workspace: tuple[Messages, Scratch, np.ndarray] | None = None

    # ------------------------------------------------------------------ pickling
    #: Derived state that is rebuilt on demand: left out of pickles.
    _CACHES = ("_prediction_moments", "_prediction_buffers", "_workspace", "_kernel_layout")

    def __getstate__(self) -> dict[str, Any]:
        """The net without its caches (layer moments, reused arrays), which are rebuilt."""
        state = self.__dict__.copy()
        for name in self._CACHES:
            state[name] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore a pickled net; arrays that arrive read-only (e.g. a memory-mapped
        joblib load) are copied, since training and prediction write into them."""
        for name, value in state.items():
            if isinstance(value, np.ndarray) and not value.flags.writeable:
                state[name] = value.copy()
        self.__dict__.update(state)

    # ------------------------------------------------------------------ architecture
    def _parse_architecture(self) -> None:
        layers = self.layers
        if not layers or not isinstance(layers[-1], Regression):
            raise ValueError(
                "the architecture must end in Regression(beta=...), e.g. [Linear(64), "
                "LeakyReLU(0.1), Linear(1), Regression(beta=0.05)]"
            )
        if sum(isinstance(layer, Regression) for layer in layers) != 1:
            raise ValueError("the architecture must contain exactly one Regression, at the end")
        if not isinstance(layers[0], Linear):
            raise ValueError(f"the first layer must be Linear, got {layers[0]!r}")
        dims = [self.in_dim]
        leaks: list[float] = []
        for position, layer in enumerate(layers[:-1]):
            if isinstance(layer, Linear):
                dims.append(layer.out_dim)
                leaks.append(math.nan)
            elif isinstance(layer, LeakyReLU):
                if not isinstance(layers[position - 1], Linear):
                    raise ValueError(
                        f"layer {position} ({layer!r}) must follow a Linear layer: two "
                        "activations in a row are not supported"
                    )
                leaks[-1] = float(layer.alpha)
            else:
                raise ValueError(f"layer {position}: unsupported layer {layer!r}")
        self.beta = float(layers[-1].beta)
        self.out_dim = dims[-1]
        self._dims = np.asarray(dims, dtype=np.int64)
        self._leak = np.asarray(leaks, dtype=np.float64)
        w_off, b_off, unit_off = [], [], []
        params = units = 0
        for n_in, n_out in itertools.pairwise(dims):
            w_off.append(params)
            params += n_in * n_out
            b_off.append(params)
            params += n_out
            unit_off.append(units)
            units += n_out
        self._w_off = np.asarray(w_off, dtype=np.int64)
        self._b_off = np.asarray(b_off, dtype=np.int64)
        self._unit_off = np.asarray(unit_off, dtype=np.int64)
        self.num_params = params
        self._num_units = units

    @property
    def _layout(self) -> Layout:
        """The architecture as the training kernel reads it."""
        return self._kernel_plan()[0]

    def _kernel_plan(self) -> tuple[Layout, np.ndarray | None]:
        """The kernel's :class:`~.kernels.Layout` and its parameter order
        (:func:`~.kernels.kernel_order`: ``None`` if it is the flat order), built once."""
        plan = getattr(self, "_kernel_layout", None)
        if plan is None:
            transposed = transposed_layers(self._dims)
            plan = (
                Layout(
                    self._dims, self._w_off, self._b_off, self._unit_off, self._leak, transposed
                ),
                kernel_order(self._dims, self._w_off, transposed, self.num_params),
            )
            self._kernel_layout = plan
        return plan

    @property
    def num_linear_layers(self) -> int:
        """Number of ``Linear`` layers (each has one weight matrix and one bias)."""
        return len(self._w_off)

    def _initial_prior(self) -> tuple[np.ndarray, np.ndarray]:
        """The priors of docs/algorithm.md §1.3: spectral-scaled random weight means,
        layer-wise variances."""
        tau = np.empty(self.num_params)
        rho = np.empty(self.num_params)
        for layer in range(self.num_linear_layers):
            n_in, n_out = int(self._dims[layer]), int(self._dims[layer + 1])
            scale = (1.0 / math.sqrt(n_in)) * min(1.0, math.sqrt(n_out / n_in))
            mean = scale * self.rng.standard_normal((n_in, n_out))
            follows_activation = layer > 0 and not math.isnan(self._leak[layer - 1])
            if follows_activation:
                var = (1.5 - min(1.0, n_out / n_in) * PRIOR_B) / (n_in * PRIOR_A + PRIOR_B)
            else:
                var = FIRST_LAYER_VAR_SCALE / n_in
            w = slice(self._w_off[layer], self._w_off[layer] + n_in * n_out)
            b = slice(self._b_off[layer], self._b_off[layer] + n_out)
            tau[w] = (mean / var).ravel()
            rho[w] = 1.0 / var
            tau[b] = 0.0
            rho[b] = 1.0 / BIAS_PRIOR_VAR
        return tau, rho

    def unflatten(self, flat: np.ndarray) -> list[dict[str, np.ndarray]]:
        """Split a flat parameter vector (…, P) into ``[{'W': (…, in, out), 'b': (…, out)}]``."""
        flat = np.asarray(flat)
        lead = flat.shape[:-1]
        out = []
        for layer in range(self.num_linear_layers):
            n_in, n_out = int(self._dims[layer]), int(self._dims[layer + 1])
            w0, b0 = int(self._w_off[layer]), int(self._b_off[layer])
            out.append(
                {
                    "W": flat[..., w0 : w0 + n_in * n_out].reshape(*lead, n_in, n_out),
                    "b": flat[..., b0 : b0 + n_out],
                }
            )
        return out

    def _flatten(
        self, parts: Sequence[dict[str, np.ndarray]], w_key: str, b_key: str, what: str
    ) -> np.ndarray:
        if len(parts) != self.num_linear_layers:
            raise ValueError(
                f"{what}: expected {self.num_linear_layers} layer dicts (one per Linear layer), "
                f"got {len(parts)}"
            )
        flat = np.empty(self.num_params)
        for layer, part in enumerate(parts):
            n_in, n_out = int(self._dims[layer]), int(self._dims[layer + 1])
            for key, shape, offset in (
                (w_key, (n_in, n_out), self._w_off[layer]),
                (b_key, (n_out,), self._b_off[layer]),
            ):
                value = np.asarray(part[key], dtype=np.float64)
                if value.shape != shape:
                    raise ValueError(
                        f"{what}: layer {layer} {key} has shape {value.shape}, expected {shape}"
                    )
                flat[offset : offset + value.size] = value.ravel()
        return flat

    # ------------------------------------------------------------------ posterior
    # The posterior is only ever replaced (never written in place), and every replacement
    # goes through these setters, which drop the layer moments that :meth:`predict` keeps.
    @property
    def _post_tau(self) -> np.ndarray:
        return self._posterior_tau

    @_post_tau.setter
    def _post_tau(self, value: np.ndarray) -> None:
        self._posterior_tau = value
        self._prediction_moments = None

    @property
    def _post_rho(self) -> np.ndarray:
        return self._posterior_rho

    @_post_rho.setter
    def _post_rho(self, value: np.ndarray) -> None:
        self._posterior_rho = value
        self._prediction_moments = None

    def posterior(self) -> list[dict[str, np.ndarray]]:
        """Posterior marginals, one dict per Linear layer: ``W_mean, W_var`` (in, out) and
        ``b_mean, b_var`` (out,)."""
        var = 1.0 / self._post_rho
        mean = self._post_tau * var
        return [
            {"W_mean": m["W"], "W_var": v["W"], "b_mean": m["b"], "b_var": v["b"]}
            for m, v in zip(self.unflatten(mean), self.unflatten(var), strict=True)
        ]

    def posterior_natural(self) -> tuple[np.ndarray, np.ndarray]:
        """The posterior as flat natural parameters ``(tau, rho)`` (copies)."""
        return self._post_tau.copy(), self._post_rho.copy()

    def set_prior(self, prior: Sequence[dict[str, np.ndarray]]) -> None:
        """Replace the initial prior (same structure as :meth:`posterior`) and forget all
        trained batches: the posterior becomes this prior."""
        mean = self._flatten(prior, "W_mean", "b_mean", "set_prior")
        var = self._flatten(prior, "W_var", "b_var", "set_prior")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var)) and np.all(var > 0)):
            raise ValueError("set_prior: means must be finite and variances finite and > 0")
        self._prior_rho = 1.0 / var
        self._prior_tau = mean * self._prior_rho
        self._post_tau = self._prior_tau.copy()
        self._post_rho = self._prior_rho.copy()
        self.num_batches_trained = 0

    def divide_out(self, message_tau: np.ndarray, message_rho: np.ndarray) -> None:
        """Remove a batch message returned earlier by :meth:`train_batch` from the
        posterior (before retraining that batch, so its data is never counted twice)."""
        new_rho = self._post_rho - message_rho
        if not np.all(new_rho > 0):
            raise ValueError(
                "divide_out: the message is not part of this posterior "
                "(the precision would become non-positive)"
            )
        self._post_tau = self._post_tau - message_tau
        self._post_rho = new_rho

    def set_posterior_natural(self, tau: np.ndarray, rho: np.ndarray) -> None:
        """Set the posterior to natural parameters ``(tau, rho)`` (flat, as
        :meth:`posterior_natural` gives them; e.g. another net's of the same architecture,
        to make a lagged target copy). The precisions must be finite and > 0."""
        tau = np.array(tau, dtype=np.float64)
        rho = np.array(rho, dtype=np.float64)
        if tau.shape != (self.num_params,) or rho.shape != (self.num_params,):
            raise ValueError(
                f"set_posterior_natural: expected two arrays of shape ({self.num_params},), "
                f"got {tau.shape} and {rho.shape}"
            )
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(rho)) and np.all(rho > 0)):
            raise ValueError("set_posterior_natural: tau must be finite and rho finite and > 0")
        self._post_tau, self._post_rho = tau, rho

    # ------------------------------------------------------------------ prediction
    def predict(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predictive mean and std (n, k) for inputs X (n, in_dim) by moment propagation
        through the posterior marginals; the std includes beta (docs/algorithm.md §1.4)."""
        X = self._check_inputs(X, "X")
        if self._prediction_moments is None:
            self._prediction_moments = layer_moments(
                self._post_tau, self._post_rho, self._dims, self._w_off, self._b_off
            )
        with np.errstate(all="ignore"):  # overflow is detected and reported below
            a_mean, std, row = propagate(
                X,
                self._prediction_moments,
                self._leak,
                self.beta * self.beta,
                self._get_prediction_buffers(X.shape[0]),
            )
        if row >= 0:
            raise NumericalHealthError(
                f"prediction for row {row} is not finite (mean {a_mean[row].tolist()}, std "
                f"{std[row].tolist()}); inputs of this size overflow the network",
                {"row": row},
            )
        return a_mean, std

    def input_gradient(
        self, X: np.ndarray, output: int | None = None, return_variance: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Exact gradient with respect to the inputs of what :meth:`predict` computes: the
        predictive mean, and with ``return_variance`` also the predictive variance
        ``std**2`` (docs/algorithm.md §1.11: moment propagation is smooth in x; chain rule
        in closed form, :mod:`ba2c.fg.gradient`).

        Returns d mean / dX of shape (n, k, in_dim), or (n, in_dim) for one ``output``
        column; with ``return_variance`` the pair ``(d mean / dX, d var / dX)``. Use: an
        off-policy Bayesian actor-critic moves the actor's pseudo targets along dQ/da of an
        FG-BNN critic ``Q(s, a)`` trained on ``np.concatenate([s, a], 1)``, which is
        ``net.input_gradient(np.concatenate([s, a], 1), output=0)[:, s.shape[1]:]``.
        Raises ``ValueError`` on bad input (as :meth:`predict`) and
        :class:`NumericalHealthError` if a gradient is not finite.
        """
        X = self._check_inputs(X, "X")
        if self._prediction_moments is None:
            self._prediction_moments = layer_moments(
                self._post_tau, self._post_rho, self._dims, self._w_off, self._b_off
            )
        with np.errstate(all="ignore"):  # overflow is detected and reported below
            d_mean, d_var, row = input_gradient(
                X, self._prediction_moments, self._leak, output, return_variance
            )
        if row >= 0:
            raise NumericalHealthError(
                f"input gradient for row {row} is not finite; inputs of this size overflow "
                "the network",
                {"row": row},
            )
        return (d_mean, d_var) if return_variance else d_mean

    def sample_parameters(
        self,
        num_samples: int,
        rng: np.random.Generator | int | None = None,
        std_scale: float = 1.0,
    ) -> np.ndarray:
        """Draws of all weights and biases from the posterior marginals: (num_samples,
        num_params), flat as :meth:`unflatten` splits them.

        The posterior is a product of independent Gaussians, one per parameter
        (docs/algorithm.md §1.2), so a draw is ``mean + std_scale * std * eps``;
        ``std_scale`` widens (> 1) or narrows (< 1) the draws. With :meth:`evaluate` each
        draw is one function from the network's posterior (e.g. for Thompson sampling);
        ``rng`` is a Generator or a seed (None: fresh entropy), so draws are reproducible
        without touching the network's own stream.
        """
        if not is_positive_int(num_samples):
            raise ValueError(f"num_samples={num_samples!r}: expected an int >= 1")
        if not (isinstance(std_scale, int | float) and math.isfinite(std_scale) and std_scale >= 0):
            raise ValueError(f"std_scale={std_scale!r}: expected a finite number >= 0")
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        var = 1.0 / self._post_rho
        mean = self._post_tau * var
        noise = rng.standard_normal((int(num_samples), self.num_params))
        return mean + (std_scale * np.sqrt(var)) * noise

    def evaluate(self, X: np.ndarray, parameters: np.ndarray) -> np.ndarray:
        """The network as a plain function at the given weights: inputs X (n, in_dim)
        through its Linear layers (and LeakyReLUs), no moments and no regression noise.

        ``parameters`` is one flat vector (num_params,), giving (n, k), or one per row of a
        stack (s, num_params) such as :meth:`sample_parameters` draws, giving (s, n, k).
        Over many draws the outputs' mean and std on X approximate :meth:`predict`'s mean
        and its std without beta (moment propagation treats each unit as Gaussian; the
        draws do not), which the tests check.
        """
        X = self._check_inputs(X, "X")
        parameters = np.asarray(parameters, dtype=np.float64)
        if parameters.ndim not in (1, 2) or parameters.shape[-1] != self.num_params:
            raise ValueError(
                f"parameters has shape {parameters.shape}, expected ({self.num_params},) or "
                f"(s, {self.num_params})"
            )
        require_finite(np.atleast_2d(parameters), "parameters")
        stacked = parameters.ndim == 2
        hidden = X
        for layer, part in enumerate(self.unflatten(parameters)):
            bias = part["b"][:, None, :] if stacked else part["b"]
            hidden = np.matmul(hidden, part["W"]) + bias
            slope = float(self._leak[layer])
            if not math.isnan(slope):
                hidden = np.where(hidden >= 0.0, hidden, slope * hidden)
        return hidden

    # ------------------------------------------------------------------ training
    def train_batch(
        self,
        X: np.ndarray,
        Y: np.ndarray,
        Y_std: np.ndarray | None = None,
        num_iterations: int = 3,
        order: np.ndarray | None = None,
        on_numerical_error: str = "raise",
    ) -> BatchResult:
        """Train on one new batch by sequential EP and fold it into the posterior
        (docs/algorithm.md §1.9).

        Args:
            X: inputs (n, in_dim).
            Y: targets (n, k); (n,) is accepted when k == 1.
            Y_std: the targets' own std (n, k), >= 0; the regression variance of an entry
                is ``beta^2 + Y_std^2``. ``None`` means zeros.
            num_iterations: passes over the batch (the paper's 3).
            order: 0-based permutation of the rows, used for every pass; by default one
                drawn from the net's seeded RNG.
            on_numerical_error: a non-finite message or a non-positive precision stops the
                batch and leaves the posterior untouched; 'raise' (default) raises
                :class:`NumericalHealthError` naming the layer, factor, example and values,
                'skip' returns a result with ``skipped=True`` instead.

        Returns:
            The batch's message and per-pass marginals (:class:`BatchResult`).
        """
        X = self._check_inputs(X, "X")
        n = X.shape[0]
        Y = self._check_targets(Y, n, "Y")
        if Y_std is None:
            Y_std = np.zeros_like(Y)
        else:
            Y_std = self._check_targets(Y_std, n, "Y_std")
            negative = np.argwhere(Y_std < 0)
            if negative.size:
                row = int(negative[0, 0])
                raise ValueError(
                    f"Y_std must be >= 0 (it is a standard deviation); row {row} "
                    f"has {Y_std[row].tolist()}"
                )
        if not is_positive_int(num_iterations):
            raise ValueError(f"num_iterations={num_iterations!r}: must be an int >= 1")
        if order is None:
            order = self.rng.permutation(n)
        else:
            order = np.asarray(order)
            if (
                order.shape != (n,)
                or not np.issubdtype(order.dtype, np.integer)
                or not np.array_equal(np.sort(order), np.arange(n))
            ):
                raise ValueError(
                    f"order must be a 0-based permutation of the {n} rows, shape ({n},) of ints"
                )
        order = np.ascontiguousarray(order, dtype=np.int64)
        if on_numerical_error not in ("raise", "skip"):
            raise ValueError(
                f"on_numerical_error={on_numerical_error!r}: expected 'raise' or 'skip'"
            )
        messages, scratch, arena = self._get_workspace(n)
        layout, kernel_params = self._kernel_plan()
        prior_tau, prior_rho = self._post_tau, self._post_rho
        if kernel_params is not None:  # some layers are stored transposed in the kernel
            prior_tau, prior_rho = prior_tau[kernel_params], prior_rho[kernel_params]
        marginals = marginals_for(arena, prior_tau, prior_rho, int(num_iterations))
        scratch.stats[:] = 0
        scratch.health[:] = 0
        train_batch_kernel(
            X,
            Y,
            Y_std,
            order,
            int(num_iterations),
            self.beta * self.beta,
            layout,
            messages,
            marginals,
            scratch,
        )
        counts = stats_to_counts(scratch.stats)
        if scratch.health[0] != HEALTH_OK:
            problem, details = self._diagnose(scratch.health, messages, marginals, kernel_params)
            if on_numerical_error == "raise":
                raise NumericalHealthError(problem, details)
            return BatchResult(
                np.zeros(self.num_params),
                np.zeros(self.num_params),
                marginals.pass_tau[:0],
                marginals.pass_rho[:0],
                counts,
                skipped=True,
                problem=problem,
            )
        # q and the batch message live in the reused workspace: copied out (into the flat
        # order).
        flat = [marginals.q_tau, marginals.q_rho, marginals.batch_tau, marginals.batch_rho]
        if kernel_params is None:
            flat = [array.copy() for array in flat]
            pass_tau, pass_rho = marginals.pass_tau, marginals.pass_rho
        else:
            flat = [_to_flat_order(array, kernel_params) for array in flat]
            pass_tau = _to_flat_order(marginals.pass_tau, kernel_params)
            pass_rho = _to_flat_order(marginals.pass_rho, kernel_params)
        self._post_tau, self._post_rho = flat[0], flat[1]
        self.num_batches_trained += 1
        return BatchResult(flat[2], flat[3], pass_tau, pass_rho, counts)

    def locate(self, index: int) -> tuple[int, str, tuple[int, ...]]:
        """``(linear layer, 'W' or 'b', position)`` of a flat parameter index."""
        for layer in range(self.num_linear_layers - 1, -1, -1):
            if index >= self._w_off[layer]:
                n_out = int(self._dims[layer + 1])
                if index >= self._b_off[layer]:
                    return layer, "b", (int(index - self._b_off[layer]),)
                k, j = divmod(int(index - self._w_off[layer]), n_out)
                return layer, "W", (k, j)
        raise IndexError(index)

    def _diagnose(
        self,
        health: np.ndarray,
        messages: Messages,
        marginals: Any,
        kernel_params: np.ndarray | None,
    ) -> tuple[str, dict[str, Any]]:
        status, it, example, slot = (int(v) for v in health)
        # ``slot`` indexes the kernel's arrays, ``index`` the flat parameter vector.
        index = slot if kernel_params is None else int(kernel_params[slot])
        layer, kind, position = self.locate(index)
        name = f"{'weight' if kind == 'W' else 'bias'} {kind}{layer}{list(position)}"
        details: dict[str, Any] = {
            "pass": it,
            "layer": layer,
            "parameter": kind,
            "position": position,
            "index": index,
        }
        if status == HEALTH_BAD_MESSAGE:
            details.update(
                example=example,
                message_tau=float(messages.params[example, 0, slot]),
                message_rho=float(messages.params[example, 1, slot]),
            )
            problem = (
                f"numerical failure in pass {it}: example {example} sent the "
                f"{name} of Linear layer {layer} a non-finite or negative-precision "
                f"message (tau={details['message_tau']!r}, "
                f"rho={details['message_rho']!r})"
            )
        else:
            details.update(
                marginal_tau=float(marginals.q_tau[slot]), marginal_rho=float(marginals.q_rho[slot])
            )
            problem = (
                f"numerical failure after pass {it}: the marginal of the {name} of "
                f"Linear layer {layer} is not a proper Gaussian "
                f"(tau={details['marginal_tau']!r}, rho={details['marginal_rho']!r})"
            )
        return problem + "; the posterior was left as before this batch", details

    def _get_prediction_buffers(self, n: int) -> PredictionBuffers | None:
        """Intermediate arrays of :meth:`predict` for n rows (grown as needed, up to
        ``MAX_REUSED_ROWS``; larger batches allocate their own)."""
        if n > MAX_REUSED_ROWS:
            return None
        if self._prediction_buffers is None or self._prediction_buffers.rows < n:
            self._prediction_buffers = PredictionBuffers([int(d) for d in self._dims[1:]], n)
        return self._prediction_buffers

    def _get_workspace(self, n: int) -> tuple[Messages, Scratch, np.ndarray]:
        """Per-example messages, scratch and the arena of the marginals
        (:func:`~.kernels.allocate_workspace`), reused across batches of the same size
        (never reset: the first pass of a batch writes before it reads)."""
        if self._workspace is None or self._workspace[0].params.shape[0] != n:
            self._workspace = allocate_workspace(
                self.num_params, self._num_units, int(self._dims.max()), n
            )
        return self._workspace

    # ------------------------------------------------------------------ validation
    def _check_inputs(self, X: np.ndarray, name: str) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 1 and self.in_dim == 1:
            X = X[:, None]
        if X.ndim != 2 or X.shape[1] != self.in_dim:
            raise ValueError(f"{name} has shape {X.shape}, expected (n, {self.in_dim})")
        require_finite(X, name)
        return np.ascontiguousarray(X)

    def _check_targets(self, Y: np.ndarray, n: int, name: str) -> np.ndarray:
        Y = np.asarray(Y, dtype=np.float64)
        if Y.ndim == 1 and self.out_dim == 1:
            Y = Y[:, None]
        if Y.shape != (n, self.out_dim):
            raise ValueError(f"{name} has shape {Y.shape}, expected ({n}, {self.out_dim})")
        require_finite(Y, name)
        return np.ascontiguousarray(Y)

    # ------------------------------------------------------------------ persistence
    def _metadata(self) -> dict[str, Any]:
        return {
            "format": FILE_FORMAT,
            "version": FILE_VERSION,
            "in_dim": self.in_dim,
            "layers": [layer_to_dict(layer) for layer in self.layers],
            "seed": self.seed if isinstance(self.seed, int | None) else None,
            "num_batches_trained": self.num_batches_trained,
            "rng_state": self.rng.bit_generator.state,
        }

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Prior and posterior in natural parameters (what a save file stores)."""
        return {
            "prior_tau": self._prior_tau,
            "prior_rho": self._prior_rho,
            "post_tau": self._post_tau,
            "post_rho": self._post_rho,
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the net to one ``.npz`` file (arrays + JSON metadata), atomically: a temp
        file in the same folder, renamed into place only once complete. Returns the path."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(path, self.to_bytes())
        return path

    def to_bytes(self) -> bytes:
        """The save-file content as bytes (to embed the net in another file)."""
        buffer = io.BytesIO()
        np.savez(buffer, metadata=np.array(json.dumps(self._metadata())), **self.state_arrays())
        return buffer.getvalue()

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> FactorGraphNet:
        """Read a file written by :meth:`save`. Raises :class:`CorruptModelFileError`
        (a ``ValueError``) naming the file and the problem if it is truncated, damaged, or
        not an FG-BNN file of a supported version; ``FileNotFoundError`` if it is missing."""
        path = Path(path)
        if not path.exists() and path.with_name(path.name + ".npz").exists():
            path = path.with_name(path.name + ".npz")
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such file")
        return cls.from_bytes(path.read_bytes(), source=str(path))

    @classmethod
    def from_bytes(cls, data: bytes, source: str = "<bytes>") -> FactorGraphNet:
        """Inverse of :meth:`to_bytes`; ``source`` names the data in error messages."""
        arrays, metadata = read_npz_with_metadata(data, source, FILE_FORMAT, FILE_VERSION)
        try:
            layers = [layer_from_dict(d) for d in metadata["layers"]]
            net = cls(int(metadata["in_dim"]), layers, seed=metadata["seed"])
            net.rng.bit_generator.state = metadata["rng_state"]
            net.num_batches_trained = int(metadata["num_batches_trained"])
            for name in ("prior_tau", "prior_rho", "post_tau", "post_rho"):
                value = np.asarray(arrays[name], dtype=np.float64)
                if value.shape != (net.num_params,):
                    raise ValueError(
                        f"array {name} has shape {value.shape}, expected "
                        f"({net.num_params},) for this architecture"
                    )
                setattr(net, "_" + name, value.copy())
        except (KeyError, TypeError, ValueError) as error:
            raise CorruptModelFileError(f"{source}: inconsistent FG-BNN file ({error})") from error
        return net


def _to_flat_order(kernel_array: np.ndarray, kernel_params: np.ndarray) -> np.ndarray:
    """A new array with the kernel's parameter axis (the last) in the flat order."""
    flat = np.empty_like(kernel_array)
    flat[..., kernel_params] = kernel_array
    return flat


def is_positive_int(value: Any) -> bool:
    """True for an int (Python or NumPy, not a bool) >= 1: a count of rows, passes, draws."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool) and value >= 1


def require_finite(values: np.ndarray, name: str) -> None:
    """Raise ``ValueError`` naming the first row of ``values`` (2-D) that is not finite."""
    bad = ~np.isfinite(values)
    if bad.any():
        row = int(np.argwhere(bad)[0, 0])
        raise ValueError(
            f"{name} contains a non-finite value (NaN or inf) in row {row}: {values[row].tolist()}"
        )


def read_npz_with_metadata(
    data: bytes, source: str, expected_format: str, supported_version: int
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Load all arrays of ``.npz`` bytes and its JSON ``metadata`` entry; raise
    :class:`CorruptModelFileError` naming ``source`` and what is wrong."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as error:
        raise CorruptModelFileError(
            f"{source}: not a readable .npz file (truncated or damaged?): {error}"
        ) from error
    if "metadata" not in arrays:
        raise CorruptModelFileError(f"{source}: no 'metadata' entry; not a file written by ba2c")
    try:
        metadata = json.loads(str(arrays.pop("metadata")))
    except json.JSONDecodeError as error:
        raise CorruptModelFileError(f"{source}: damaged metadata ({error})") from error
    if not isinstance(metadata, dict) or metadata.get("format") != expected_format:
        found = metadata.get("format") if isinstance(metadata, dict) else type(metadata).__name__
        raise CorruptModelFileError(
            f"{source}: holds {found!r}, expected a {expected_format!r} file"
        )
    if metadata.get("version") != supported_version:
        raise CorruptModelFileError(
            f"{source}: file format version {metadata.get('version')!r}; this ba2c reads "
            f"version {supported_version}"
        )
    return arrays, metadata
