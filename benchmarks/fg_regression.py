"""FGRegressor against ridge regression on scikit-learn's diabetes data.

Ten random 90/10 splits; per model the test RMSE (and its ratio to ridge's), the test
log-likelihood per point (ridge: Gaussian with its residual std, the usual plug-in), and
the wall time of fit + predict. ``default`` is the estimator's defaults (one hidden layer
of 50, 5 epochs, learned noise); ``old defaults`` is 64-64, 1 epoch and a fixed beta. The
bar for the defaults: RMSE <= 1.10x ridge (goal 1.0x) and a log-likelihood at least
ridge's.

Run: ``python benchmarks/fg_regression.py [--splits 10] [--configs default,...]``.
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from sklearn.datasets import load_diabetes
from sklearn.linear_model import RidgeCV
from sklearn.model_selection import train_test_split

from ba2c.fg import FGRegressor

#: Named FGRegressor settings to compare (``default`` is the estimator's defaults).
CONFIGS: dict[str, dict] = {
    "default": {},
    "old defaults": {"noise": "fixed", "beta": 0.05, "hidden_layer_sizes": (64, 64), "epochs": 1},
    "fixed beta 0.05": {"noise": "fixed", "beta": 0.05},
    "learned 64-64 x3": {"hidden_layer_sizes": (64, 64), "epochs": 3},
    "learned 50 x1": {"epochs": 1},
    "learned linear x5": {"hidden_layer_sizes": ()},
}


def gaussian_log_likelihood(y: np.ndarray, mean: np.ndarray, std: np.ndarray) -> float:
    """Mean log density of ``y`` under independent Gaussians."""
    return float(np.mean(-0.5 * np.log(2 * math.pi * std**2) - 0.5 * ((y - mean) / std) ** 2))


def evaluate(make, X: np.ndarray, y: np.ndarray, splits: int) -> dict[str, float]:
    rmse, loglik, seconds = [], [], []
    for split in range(splits):
        X_train, X_test, y_train, y_test = train_test_split(X, y, test_size=0.1, random_state=split)
        started = time.perf_counter()
        mean, std = make(X_train, y_train, X_test)
        seconds.append(time.perf_counter() - started)
        rmse.append(float(np.sqrt(np.mean((y_test - mean) ** 2))))
        loglik.append(gaussian_log_likelihood(y_test, mean, std))
    return {
        "rmse": float(np.mean(rmse)),
        "loglik": float(np.mean(loglik)),
        "seconds": float(np.mean(seconds)),
    }


def ridge(X_train, y_train, X_test):
    model = RidgeCV(alphas=np.logspace(-3, 3, 13)).fit(X_train, y_train)
    residual = y_train - model.predict(X_train)
    std = np.sqrt(np.sum(residual**2) / (len(y_train) - X_train.shape[1] - 1))
    mean = model.predict(X_test)
    return mean, np.full_like(mean, std)


def fg(settings: dict):
    def make(X_train, y_train, X_test):
        model = FGRegressor(**settings).fit(X_train, y_train)
        return model.predict(X_test, return_std=True)

    return make


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--splits", type=int, default=10)
    parser.add_argument(
        "--configs", default=",".join(CONFIGS), help="comma-separated names of CONFIGS"
    )
    args = parser.parse_args()
    X, y = load_diabetes(return_X_y=True)
    fg(CONFIGS["default"])(X[:50], y[:50], X[:5])  # compile the kernels before timing
    reference = evaluate(ridge, X, y, args.splits)
    print(f"diabetes ({len(y)} rows, {X.shape[1]} features), {args.splits} random 90/10 splits")
    print(
        f"{'model':<22} {'RMSE':>8} {'x ridge':>8} {'test LL':>9} {'LL - ridge':>11} {'s/split':>8}"
    )
    print(
        f"{'ridge (RidgeCV)':<22} {reference['rmse']:8.2f} {1.0:8.3f} "
        f"{reference['loglik']:9.3f} {0.0:11.3f} {reference['seconds']:8.3f}"
    )
    for name in args.configs.split(","):
        result = evaluate(fg(CONFIGS[name]), X, y, args.splits)
        ratio = result["rmse"] / reference["rmse"]
        gap = result["loglik"] - reference["loglik"]
        print(
            f"{'FG ' + name:<22} {result['rmse']:8.2f} {ratio:8.3f} {result['loglik']:9.3f} "
            f"{gap:11.3f} {result['seconds']:8.3f}",
            flush=True,
        )
        if name == "default":
            verdict = (
                "meets the goal"
                if ratio <= 1.0 and gap >= 0
                else "meets the requirement"
                if ratio <= 1.10 and gap >= 0
                else "DOES NOT MEET the requirement"
            )
            print(
                f"  defaults: RMSE {ratio:.3f}x ridge (required <= 1.10, goal <= 1.0), "
                f"log-likelihood {gap:+.3f} vs ridge (required >= 0): {verdict}"
            )


if __name__ == "__main__":
    main()
