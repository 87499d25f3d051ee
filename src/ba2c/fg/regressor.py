"""``FGRegressor``: the FG-BNN behind scikit-learn conventions.

``fit`` splits the data into fixed batches and trains them in turn; with ``epochs > 1``
every batch is revisited, and its previous message is divided out of the posterior first,
so that no data point is ever counted twice (the batches then behave as EP sites).
``partial_fit`` trains one new batch on top of what was learnt (continual learning,
docs/algorithm.md §1.9).

Observation noise (``noise="learned"``, the default) is inferred with the weights. The
weights are trained by EP (docs/algorithm.md §1.8) under the current noise variance ``s2``
(given to the network as a per-target std on top of its floor ``beta``); after each epoch,
``s2`` is the maximum-likelihood noise of the Gaussian predictive at the training points,
``argmax_s2 sum_i log N(y_i; mean_i, var_i + s2)``, where ``mean_i, var_i`` are the
weights' predictive moments (a type-II maximum-likelihood step given the posterior). Each
batch's old message is divided out before it is retrained under the new ``s2``, so no
data point counts twice. The first epoch uses ``s2 = 1``, the standardised target's own
variance (the weights start strongly regularised and sharpen as the noise is learned).
Why not the variational-EM update ``s2 = mean_i[(y_i - mean_i)^2 + var_i]`` (the Gamma
posterior of probabilistic backpropagation)? Its fixed point is the evidence maximum for
exact posteriors, but the factorised posterior's ``var_i`` is too large, so it inflates
the noise and the predictive std comes out wider than the errors (under-confident);
``benchmarks/fg_regression.py`` measures the test log-likelihood of what is used here.
``partial_fit`` estimates ``s2`` on each new batch and averages it with the earlier
estimate, weighted by the rows seen. ``noise="fixed"`` keeps the fixed noise std
``beta``, as BA2C's approximators do.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from .layers import default_layers
from .network import FactorGraphNet, is_positive_int, require_finite

NOISE_MODES = ("learned", "fixed")


class FGRegressor(RegressorMixin, BaseEstimator):
    """Bayesian neural-network regressor trained by sequential expectation propagation.

    Args:
        hidden_layer_sizes: widths of the hidden layers (each followed by a LeakyReLU);
            ``()`` gives Bayesian linear regression.
        leak: LeakyReLU slope for negative inputs.
        noise: ``"learned"`` (default): infer the noise precision with the weights (see
            the module docstring); ``"fixed"``: the noise std is ``beta``.
        beta: the fixed noise std (``noise="fixed"``), or the floor of the learned noise
            std, in units of the standardised target when ``standardize`` is on, else of
            the target. It is the minimum predictive std either way.
        batch_size: rows per EP batch in :meth:`fit`.
        epochs: passes of :meth:`fit` over all batches (later ones replace each batch's
            earlier message instead of adding to it).
        num_iterations: EP passes over each batch (the paper's 3).
        standardize: scale inputs and targets to zero mean and unit variance (statistics
            of the data given to :meth:`fit`, or of the first :meth:`partial_fit` call);
            predictions are returned in the original units.
        random_state: seed of the prior means, batch split and example orders.
    """

    def __init__(
        self,
        hidden_layer_sizes: Sequence[int] = (50,),
        leak: float = 0.1,
        noise: str = "learned",
        beta: float = 0.05,
        batch_size: int = 256,
        epochs: int = 5,
        num_iterations: int = 3,
        standardize: bool = True,
        random_state: int | None = 0,
    ) -> None:
        self.hidden_layer_sizes = hidden_layer_sizes
        self.leak = leak
        self.noise = noise
        self.beta = beta
        self.batch_size = batch_size
        self.epochs = epochs
        self.num_iterations = num_iterations
        self.standardize = standardize
        self.random_state = random_state

    # ------------------------------------------------------------------ fitting
    def _check_settings(self) -> None:
        """Raise ``ValueError`` naming the first constructor argument out of range."""
        for name in ("batch_size", "epochs", "num_iterations"):
            value = getattr(self, name)
            if not is_positive_int(value):
                raise ValueError(f"{name}={value!r}: must be an int >= 1")
        if self.noise not in NOISE_MODES:
            raise ValueError(f"noise={self.noise!r}: must be one of {NOISE_MODES}")
        if not (
            isinstance(self.beta, int | float | np.floating)
            and math.isfinite(self.beta)
            and self.beta > 0
        ):
            raise ValueError(f"beta={self.beta!r}: must be a finite float > 0")

    def _build(self, X: np.ndarray, y: np.ndarray) -> None:
        """Fix the architecture and the standardisation from the first data seen."""
        self._check_settings()
        self.n_features_in_ = X.shape[1]
        self._y_was_1d = y.ndim == 1
        targets = y.reshape(len(y), -1)
        self.n_outputs_ = targets.shape[1]
        if self.standardize:
            self.x_mean_ = X.mean(axis=0)
            self.x_scale_ = _safe_scale(X.std(axis=0))
            self.y_mean_ = targets.mean(axis=0)
            self.y_scale_ = _safe_scale(targets.std(axis=0))
        else:
            self.x_mean_ = np.zeros(X.shape[1])
            self.x_scale_ = np.ones(X.shape[1])
            self.y_mean_ = np.zeros(self.n_outputs_)
            self.y_scale_ = np.ones(self.n_outputs_)
        layers = default_layers(
            self.n_outputs_, self.beta, tuple(self.hidden_layer_sizes), self.leak
        )
        self.net_ = FactorGraphNet(self.n_features_in_, layers, seed=self.random_state)
        self._batch_messages: list[tuple[np.ndarray, np.ndarray]] = []
        # Learned noise: the variance per output (standardised units) and the rows its
        # estimate rests on; before any estimate, the standardised target's variance.
        self.noise_variance_ = np.ones(self.n_outputs_)
        self._noise_rows = 0

    @property
    def noise_std_(self) -> np.ndarray:
        """The noise std per output, in the target's units (``beta`` when fixed)."""
        return np.sqrt(self._noise_variance()) * self.y_scale_

    def _noise_variance(self) -> np.ndarray:
        """Noise variance per output (standardised units), never below ``beta^2``."""
        floor = float(self.beta) ** 2
        if self.noise == "fixed":
            return np.full(self.n_outputs_, floor)
        return np.maximum(self.noise_variance_, floor)

    def _target_std(self, ss: np.ndarray | None, n: int) -> np.ndarray | None:
        """Per-target std given to the network on top of its floor ``beta``: the learned
        noise beyond the floor, combined with the targets' own std."""
        if self.noise == "fixed":
            return ss
        extra = np.broadcast_to(
            self._noise_variance() - float(self.beta) ** 2, (n, self.n_outputs_)
        )
        return np.sqrt(extra if ss is None else extra + ss**2)

    def _update_noise(self, Xs: np.ndarray, ys: np.ndarray, accumulate: bool) -> None:
        """Re-estimate the noise from the rows ``Xs`` (all rows of ``fit``); with
        ``accumulate`` (``partial_fit``), average the new batch's estimate with the
        earlier one, weighted by rows."""
        if self.noise == "fixed":
            return
        mean, std = self.net_.predict(Xs)
        floor = float(self.beta) ** 2
        weights_var = np.maximum(std**2 - floor, 0.0)
        estimate = np.array(
            [
                noise_variance_ml((ys[:, j] - mean[:, j]) ** 2, weights_var[:, j], floor)
                for j in range(self.n_outputs_)
            ]
        )
        if accumulate and self._noise_rows:
            total = self._noise_rows + len(Xs)
            estimate = (self._noise_rows * self.noise_variance_ + len(Xs) * estimate) / total
            self._noise_rows = total
        else:
            self._noise_rows = len(Xs)
        self.noise_variance_ = estimate

    def _scaled(self, X: np.ndarray, y: np.ndarray | None, y_std: np.ndarray | None):
        Xs = (X - self.x_mean_) / self.x_scale_
        ys = None if y is None else (y.reshape(len(y), -1) - self.y_mean_) / self.y_scale_
        ss = None if y_std is None else np.asarray(y_std, float).reshape(len(X), -1) / self.y_scale_
        return Xs, ys, ss

    def fit(self, X: np.ndarray, y: np.ndarray, y_std: np.ndarray | None = None) -> FGRegressor:
        """Learn from scratch on ``X`` (n, d) and ``y`` (n,) or (n, k).

        ``y_std`` optionally gives each target's own std (same shape as ``y``). The rows
        are split once into batches of ``batch_size``; each epoch trains every batch, and
        from the second epoch on a batch's previous message is divided out first. With
        learned noise, the noise posterior is updated after every epoch.
        """
        X, y = self._check_xy(X, y, reset=True)
        self._build(X, y)
        Xs, ys, ss = self._scaled(X, y, y_std)
        order = self.net_.rng.permutation(len(X))
        batches = [
            order[start : start + self.batch_size] for start in range(0, len(X), self.batch_size)
        ]
        self._batch_messages = []
        for epoch in range(self.epochs):
            for index, rows in enumerate(batches):
                if epoch > 0:
                    self.net_.divide_out(*self._batch_messages[index])
                target_std = self._target_std(None if ss is None else ss[rows], len(rows))
                result = self.net_.train_batch(
                    Xs[rows], ys[rows], target_std, num_iterations=self.num_iterations
                )
                message = (result.message_tau, result.message_rho)
                if epoch == 0:
                    self._batch_messages.append(message)
                else:
                    self._batch_messages[index] = message
            self._update_noise(Xs, ys, accumulate=False)
        return self

    def partial_fit(
        self, X: np.ndarray, y: np.ndarray, y_std: np.ndarray | None = None
    ) -> FGRegressor:
        """Train on one new batch on top of the current posterior (continual learning).
        The first call fixes the architecture and the standardisation statistics."""
        first = not hasattr(self, "net_")
        X, y = self._check_xy(X, y, reset=first)
        if first:
            self._build(X, y)
        Xs, ys, ss = self._scaled(X, y, y_std)
        self.net_.train_batch(
            Xs, ys, self._target_std(ss, len(Xs)), num_iterations=self.num_iterations
        )
        self._update_noise(Xs, ys, accumulate=True)
        return self

    # ------------------------------------------------------------------ prediction
    def predict(
        self, X: np.ndarray, return_std: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Predictive mean (and std: the weights' uncertainty plus the noise, never below
        beta) in the target's units."""
        check_is_fitted(self, "net_")
        X = validate_data(self, X, reset=False, dtype=np.float64, ensure_all_finite=False)
        require_finite(X, "X")
        mean, std = self.net_.predict((X - self.x_mean_) / self.x_scale_)
        if self.noise != "fixed":  # the net's std holds beta^2: swap it for the noise's
            var_f = np.maximum(std**2 - float(self.beta) ** 2, 0.0)
            std = np.sqrt(var_f + self._noise_variance())
        mean = mean * self.y_scale_ + self.y_mean_
        std = std * self.y_scale_
        if self._y_was_1d:
            mean, std = mean[:, 0], std[:, 0]
        return (mean, std) if return_std else mean

    def sample_y(
        self,
        X: np.ndarray,
        n_samples: int = 1,
        random_state: int | np.random.Generator | None = 0,
    ) -> np.ndarray:
        """Functions drawn from the posterior, evaluated at X, in the target's units, as
        ``GaussianProcessRegressor.sample_y``: (n_samples_X, n_samples), or
        (n_samples_X, n_targets, n_samples) for 2-D targets.

        Each draw is one network whose weights come from the posterior marginals
        (:meth:`FactorGraphNet.sample_parameters`, :meth:`FactorGraphNet.evaluate`): the
        weights' uncertainty without the noise, so the draws' std approximates
        ``sqrt(std**2 - noise_std_**2)`` of :meth:`predict` (exactly without hidden layers).
        Add ``noise_std_`` times a standard normal to a draw for simulated observations.
        ``random_state``: a seed or a ``numpy.random.Generator`` (None: fresh entropy).
        """
        check_is_fitted(self, "net_")
        X = validate_data(self, X, reset=False, dtype=np.float64, ensure_all_finite=False)
        require_finite(X, "X")
        if not is_positive_int(n_samples):
            raise ValueError(f"n_samples={n_samples!r}: expected an int >= 1")
        draws = self.net_.sample_parameters(n_samples, rng=random_state)
        functions = self.net_.evaluate((X - self.x_mean_) / self.x_scale_, draws)
        functions = functions * self.y_scale_ + self.y_mean_  # (n_samples, n, k)
        samples = np.moveaxis(functions, 0, -1)  # (n, k, n_samples)
        return samples[:, 0, :] if self._y_was_1d else samples

    def _check_xy(self, X, y, reset: bool) -> tuple[np.ndarray, np.ndarray]:
        """scikit-learn's input validation (shapes, dtypes, sparse and complex input,
        ``n_features_in_``), then the non-finite check that names the row."""
        try:
            X, y = validate_data(
                self,
                X,
                y,
                reset=reset,
                multi_output=True,
                y_numeric=True,
                dtype=np.float64,
                ensure_all_finite=False,
            )
        except ValueError as error:
            if "inconsistent numbers of samples" not in str(error):
                raise
            shape_x, shape_y = np.shape(X), np.shape(y)
            raise ValueError(
                f"y has shape {shape_y}, expected ({shape_x[0]},) or "
                f"({shape_x[0]}, k): one target row per row of X"
            ) from error
        require_finite(X, "X")
        require_finite(y.reshape(len(y), -1), "y")
        if not reset and y.reshape(len(y), -1).shape[1] != self.n_outputs_:
            raise ValueError(
                f"y has {y.reshape(len(y), -1).shape[1]} outputs, but this "
                f"regressor was fitted with {self.n_outputs_}"
            )
        return X, y

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags


def noise_variance_ml(
    squared_residual: np.ndarray, weights_var: np.ndarray, floor: float, iterations: int = 80
) -> float:
    """``argmax_s2 sum_i log N(r_i; 0, v_i + s2)`` over ``s2 >= floor``: golden-section
    search on ``log s2`` (the negative log-likelihood is unimodal there for the
    residuals met in practice; the bracket spans ``floor`` to 100x the largest residual)."""

    def loss(log_s2: float) -> float:
        total = weights_var + math.exp(log_s2)
        return float(np.sum(np.log(total) + squared_residual / total))

    low = math.log(floor)
    high = math.log(max(100.0 * float(np.max(squared_residual, initial=0.0)), 10.0 * floor))
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = high - ratio * (high - low), low + ratio * (high - low)
    loss_a, loss_b = loss(a), loss(b)
    for _ in range(iterations):
        if loss_a <= loss_b:
            high, b, loss_b = b, a, loss_a
            a = high - ratio * (high - low)
            loss_a = loss(a)
        else:
            low, a, loss_a = a, b, loss_b
            b = low + ratio * (high - low)
            loss_b = loss(b)
    best = min((loss(low), low), (loss_a, a), (loss_b, b), (loss(high), high))[1]
    return math.exp(best)


def _safe_scale(scale: np.ndarray) -> np.ndarray:
    """A constant column keeps scale 1 instead of dividing by zero."""
    return np.where(scale > 0, scale, 1.0)
