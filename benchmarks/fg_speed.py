"""Speed of the FG-BNN on this machine (issue: FG-BNN engine, benchmark section).

Prints, as medians after JIT warm-up, ms per ``train_batch`` (256 examples, 3 EP passes)
and per ``predict`` of 256 rows for the 3-64-64-1 and 17-64-64-6 shapes, and ms of one
Adam step of the same-shape PyTorch MLP (64-64 tanh, MSE) on the same batch, with the
ratio. Run: ``python benchmarks/fg_speed.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from ba2c.fg import FactorGraphNet, default_layers

BATCH = 256
SHAPES = [(3, 1), (17, 6)]
REQUIRED = {"train": 25.0, "predict": 1.5}
GOAL = {"train": 12.0, "predict": 0.4}


def median_ms(fn, repeats: int) -> float:
    fn()
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def torch_adam_step_ms(in_dim: int, out_dim: int, X: np.ndarray, Y: np.ndarray,
                       repeats: int) -> float | None:
    try:
        import torch
    except ImportError:
        return None
    torch.set_num_threads(1)
    model = torch.nn.Sequential(torch.nn.Linear(in_dim, 64), torch.nn.Tanh(),
                                torch.nn.Linear(64, 64), torch.nn.Tanh(),
                                torch.nn.Linear(64, out_dim)).double()
    optimizer = torch.optim.Adam(model.parameters(), lr=0.003)
    inputs, targets = torch.from_numpy(X), torch.from_numpy(Y)

    def step() -> None:
        optimizer.zero_grad()
        loss = torch.nn.functional.mse_loss(model(inputs), targets)
        loss.backward()
        optimizer.step()

    return median_ms(step, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"{'shape':<12}{'train_batch ms':>16}{'predict ms':>12}{'torch Adam ms':>15}"
          f"{'train/Adam':>12}")
    results = {}
    for in_dim, out_dim in SHAPES:
        net = FactorGraphNet(in_dim, default_layers(out_dim, 0.05), seed=0)
        X = rng.normal(size=(BATCH, in_dim))
        Y = np.tanh(X[:, :1] + X[:, -1:]) * np.ones((1, out_dim))
        Y_std = np.full_like(Y, 0.1)
        train = median_ms(lambda net=net, X=X, Y=Y, S=Y_std: net.train_batch(X, Y, S),
                          args.repeats)
        predict = median_ms(lambda net=net, X=X: net.predict(X), args.repeats * 10)
        adam = torch_adam_step_ms(in_dim, out_dim, X, Y, args.repeats * 4)
        results[(in_dim, out_dim)] = (train, predict)
        shape = f"{in_dim}-64-64-{out_dim}"
        adam_text = f"{adam:15.3f}{train / adam:12.1f}" if adam else f"{'n/a':>15}{'n/a':>12}"
        print(f"{shape:<12}{train:16.2f}{predict:12.3f}{adam_text}")
    train, predict = results[(3, 1)]
    for name, value in (("train", train), ("predict", predict)):
        status = ("meets goal" if value <= GOAL[name] else
                  "meets requirement" if value <= REQUIRED[name] else "TOO SLOW")
        print(f"3-64-64-1 {name}: {value:.3f} ms (required <= {REQUIRED[name]}, "
              f"goal <= {GOAL[name]}): {status}")


if __name__ == "__main__":
    main()
