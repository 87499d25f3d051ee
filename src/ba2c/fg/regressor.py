"""``FGRegressor``: the FG-BNN behind scikit-learn conventions.

``fit`` splits the data into fixed batches and trains them in turn; with ``epochs > 1``
every batch is revisited, and its previous message is divided out of the posterior first,
so that no data point is ever counted twice (the batches then behave as EP sites).
``partial_fit`` trains one new batch on top of what was learnt (continual learning,
spec §1 "Across batches").

Observation noise (``noise="learned"``, the default) is inferred with the weights by
mean-field variational Bayes: the noise precision ``g`` of each output has a Gamma prior
``Gamma(a0, b0)`` and a Gamma posterior ``q(g) = Gamma(a0 + n/2, b0 + S/2)``, with
``S = sum_i E_q(w)[(y_i - f(x_i))^2] = sum_i (y_i - mean_i)^2 + var_i`` from the network's
predictive moments at the training points. The weights are trained (by EP, spec §1) with
the likelihood variance ``1 / E[g]``, the noise's VB point estimate, passed to the
network as a per-target std on top of the floor ``beta``. ``fit`` alternates the two
updates once per epoch (each batch's old message is divided out and retrained under the
current noise), which is coordinate ascent on the variational bound, so it cannot count
data twice. Prediction adds the noise's posterior mean variance ``E[1/g] = b/(a - 1)`` to
the weights' predictive variance. The default prior ``Gamma(6, 6)`` (on the standardised
target: noise variance about 1, worth 12 pseudo-observations) is the one probabilistic
backpropagation uses (Hernandez-Lobato & Adams, 2015). ``noise="fixed"`` keeps the
spec's fixed noise std ``beta``, as BA2C's approximators do.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any

import numpy as np

from .layers import LeakyReLU, Linear, Regression
from .network import FactorGraphNet, require_finite

NOISE_MODES = ("learned", "fixed")


class FGRegressor:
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
        noise_prior: ``(a0, b0)`` of the Gamma prior on each output's noise precision
            (``noise="learned"``).
        batch_size: rows per EP batch in :meth:`fit`.
        epochs: passes of :meth:`fit` over all batches (later ones replace each batch's
            earlier message instead of adding to it).
        num_iterations: EP passes over each batch (spec default 3).
        standardize: scale inputs and targets to zero mean and unit variance (statistics
            of the data given to :meth:`fit`, or of the first :meth:`partial_fit` call);
            predictions are returned in the original units.
        random_state: seed of the prior means, batch split and example orders.
    """

    def __init__(
        self,
        hidden_layer_sizes: Sequence[int] = (64, 64),
        leak: float = 0.1,
        noise: str = "learned",
        beta: float = 0.05,
        noise_prior: tuple[float, float] = (6.0, 6.0),
        batch_size: int = 256,
        epochs: int = 1,
        num_iterations: int = 3,
        standardize: bool = True,
        random_state: int | None = 0,
    ) -> None:
        self.hidden_layer_sizes = hidden_layer_sizes
        self.leak = leak
        self.noise = noise
        self.beta = beta
        self.noise_prior = noise_prior
        self.batch_size = batch_size
        self.epochs = epochs
        self.num_iterations = num_iterations
        self.standardize = standardize
        self.random_state = random_state

    # ------------------------------------------------------------------ sklearn protocol
    @classmethod
    def _param_names(cls) -> list[str]:
        signature = inspect.signature(cls.__init__)
        return [name for name in signature.parameters if name != "self"]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Constructor parameters, as scikit-learn's ``get_params``."""
        return {name: getattr(self, name) for name in self._param_names()}

    def set_params(self, **params: Any) -> FGRegressor:
        """Set constructor parameters (takes effect at the next :meth:`fit`)."""
        valid = self._param_names()
        for name, value in params.items():
            if name not in valid:
                raise ValueError(f"invalid parameter {name!r} for FGRegressor; valid: {valid}")
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{name}={value!r}" for name, value in self.get_params().items())
        return f"FGRegressor({args})"

    # ------------------------------------------------------------------ fitting
    def _validate_params(self) -> None:
        for name in ("batch_size", "epochs", "num_iterations"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name}={value!r}: must be an int >= 1")
        if self.noise not in NOISE_MODES:
            raise ValueError(f"noise={self.noise!r}: must be one of {NOISE_MODES}")
        prior = np.asarray(self.noise_prior, dtype=np.float64)
        if prior.shape != (2,) or not np.all(np.isfinite(prior)) or np.any(prior <= 0):
            raise ValueError(f"noise_prior={self.noise_prior!r}: must be (a0, b0), both > 0")

    def _build(self, X: np.ndarray, y: np.ndarray) -> None:
        """Fix the architecture and the standardisation from the first data seen."""
        self._validate_params()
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
        layers: list = []
        for width in self.hidden_layer_sizes:
            layers += [Linear(int(width)), LeakyReLU(self.leak)]
        layers += [Linear(self.n_outputs_), Regression(self.beta)]
        self.net_ = FactorGraphNet(self.n_features_in_, layers, seed=self.random_state)
        self._batch_messages: list[tuple[np.ndarray, np.ndarray]] = []
        a0, b0 = map(float, self.noise_prior)
        self.noise_shape_ = a0
        self.noise_rate_ = np.full(self.n_outputs_, b0)

    @property
    def noise_std_(self) -> np.ndarray:
        """The noise std per output in the target's units: ``beta`` (fixed), or the
        learned noise's posterior mean variance ``E[1/g]``, square-rooted."""
        return np.sqrt(self._noise_variance(predictive=True)) * self.y_scale_

    def _noise_variance(self, predictive: bool) -> np.ndarray:
        """Noise variance per output (standardised units): for training the VB point
        estimate ``1/E[g] = b/a``; for prediction ``E[1/g] = b/(a - 1)``. Never below
        ``beta^2``."""
        floor = float(self.beta) ** 2
        if self.noise == "fixed":
            return np.full(self.n_outputs_, floor)
        shape = self.noise_shape_ - 1.0 if predictive else self.noise_shape_
        variance = self.noise_rate_ / shape if shape > 0 else np.full(self.n_outputs_, np.inf)
        return np.maximum(variance, floor)

    def _target_std(self, ss: np.ndarray | None, n: int) -> np.ndarray | None:
        """Per-target std given to the network on top of its floor ``beta``: the learned
        noise beyond the floor, combined with the targets' own std."""
        if self.noise == "fixed":
            return ss
        extra = np.broadcast_to(self._noise_variance(predictive=False) - self.beta**2,
                                (n, self.n_outputs_))
        own = 0.0 if ss is None else ss**2
        return np.sqrt(extra + own)

    def _update_noise(self, Xs: np.ndarray, ys: np.ndarray, accumulate: bool) -> None:
        """``q(g) = Gamma(a0 + N/2, b0 + S/2)`` from the expected squared residuals ``S``
        of the rows ``Xs``: all the rows of ``fit``, or, with ``accumulate``, one new
        batch of ``partial_fit`` added to the current ``q(g)``."""
        if self.noise == "fixed":
            return
        mean, std = self.net_.predict(Xs)
        var_f = np.maximum(std**2 - float(self.beta) ** 2, 0.0)
        half_residual = 0.5 * ((ys - mean) ** 2 + var_f).sum(axis=0)
        if accumulate:
            self.noise_shape_ += 0.5 * len(Xs)
            self.noise_rate_ = self.noise_rate_ + half_residual
        else:
            a0, b0 = map(float, self.noise_prior)
            self.noise_shape_ = a0 + 0.5 * len(Xs)
            self.noise_rate_ = b0 + half_residual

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
        X, y = _check_xy(X, y)
        self._build(X, y)
        Xs, ys, ss = self._scaled(X, y, y_std)
        order = self.net_.rng.permutation(len(X))
        batches = [order[start:start + self.batch_size]
                   for start in range(0, len(X), self.batch_size)]
        self._batch_messages = []
        for epoch in range(self.epochs):
            for index, rows in enumerate(batches):
                if epoch > 0:
                    self.net_.divide_out(*self._batch_messages[index])
                target_std = self._target_std(None if ss is None else ss[rows], len(rows))
                result = self.net_.train_batch(Xs[rows], ys[rows], target_std,
                                               num_iterations=self.num_iterations)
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
        X, y = _check_xy(X, y)
        if not hasattr(self, "net_"):
            self._build(X, y)
        elif X.shape[1] != self.n_features_in_:
            raise ValueError(f"X has {X.shape[1]} features, but this regressor was fitted "
                             f"with {self.n_features_in_}")
        Xs, ys, ss = self._scaled(X, y, y_std)
        self.net_.train_batch(Xs, ys, self._target_std(ss, len(Xs)),
                              num_iterations=self.num_iterations)
        self._update_noise(Xs, ys, accumulate=True)
        return self

    # ------------------------------------------------------------------ prediction
    def predict(
        self, X: np.ndarray, return_std: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Predictive mean (and std: the weights' uncertainty plus the noise, never below
        beta) in the target's units."""
        if not hasattr(self, "net_"):
            raise RuntimeError("this FGRegressor is not fitted yet: call fit or partial_fit "
                               "first")
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_features_in_:
            raise ValueError(f"X has shape {X.shape}, expected (n, {self.n_features_in_})")
        mean, std = self.net_.predict((X - self.x_mean_) / self.x_scale_)
        if self.noise != "fixed":  # the net's std holds beta^2: swap it for the noise's
            var_f = np.maximum(std**2 - float(self.beta) ** 2, 0.0)
            std = np.sqrt(var_f + self._noise_variance(predictive=True))
        mean = mean * self.y_scale_ + self.y_mean_
        std = std * self.y_scale_
        if self._y_was_1d:
            mean, std = mean[:, 0], std[:, 0]
        return (mean, std) if return_std else mean

    def score(self, X: np.ndarray, y: np.ndarray) -> float:
        """Coefficient of determination R^2 of the predictive mean (averaged over outputs)."""
        y = np.asarray(y, dtype=np.float64).reshape(len(X), -1)
        pred = np.asarray(self.predict(X)).reshape(len(X), -1)
        residual = ((y - pred) ** 2).sum(axis=0)
        total = ((y - y.mean(axis=0)) ** 2).sum(axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            r2 = np.where(total > 0, 1.0 - residual / total, 0.0)
        return float(r2.mean())


def _safe_scale(scale: np.ndarray) -> np.ndarray:
    """A constant column keeps scale 1 instead of dividing by zero."""
    return np.where(scale > 0, scale, 1.0)


def _check_xy(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"X has shape {X.shape}, expected a 2-D array (n_samples, n_features)")
    if y.ndim not in (1, 2) or len(y) != len(X):
        raise ValueError(f"y has shape {y.shape}, expected ({len(X)},) or ({len(X)}, k)")
    if len(X) == 0:
        raise ValueError("X is empty: at least one sample is needed")
    require_finite(X, "X")
    require_finite(y.reshape(len(y), -1), "y")
    return X, y
