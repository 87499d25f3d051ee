"""IVON MLP approximator (docs/algorithm.md §2.8, §5.8): the 64-64 tanh MLP trained by
the IVON variational optimiser (ivon-opt; lr 0.1, effective sample size 256000). Each
update averages the gradients of ``train_samples`` posterior samples (1 for the actor, 10
for the critic); prediction draws ``predict_samples`` (10) posterior samples and returns
their mean and their std **plus** beta, as the reference implementation does: the actor uses
the population std (``std_ddof=0``) + 0.05, the critic the sample std (``std_ddof=1``) +
0.4. Adding beta linearly keeps the posterior's spread visible: in quadrature, a spread of
0.02 beside beta 0.05 would move the std by only 0.004 and the IVON actor would explore with
an almost fixed std."""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np

from .torch_mlp import build_mlp, torch

try:
    import ivon
except ImportError as error:  # pragma: no cover - exercised only without ivon-opt
    raise ImportError(
        "the 'ivon' approximator needs the ivon-opt package: pip install ivon-opt"
    ) from error


class IVONApproximator:
    """Variational-Bayes MLP whose std comes from posterior samples."""

    kind = "ivon"

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        beta: float,
        seed: int,
        hidden_sizes: Sequence[int] = (64, 64),
        *,
        lr: float = 0.1,
        ess: float = 256000.0,
        train_samples: int = 1,
        predict_samples: int = 10,
        std_ddof: int = 0,
    ) -> None:
        torch.set_num_threads(1)
        self.beta = float(beta)
        self.train_samples = train_samples
        self.predict_samples = predict_samples
        self.std_ddof = std_ddof
        self.seed = seed
        init_seed, sampling_seed = (
            int(child.generate_state(1, dtype=np.uint64)[0])
            for child in np.random.SeedSequence(seed).spawn(2)
        )
        with torch.random.fork_rng():
            torch.manual_seed(init_seed)
            self.model = build_mlp(in_dim, out_dim, hidden_sizes)
        self.optimizer = ivon.IVON(self.model.parameters(), lr=lr, ess=ess)
        # IVON samples with torch's global generator; keep a private state for it so runs
        # are reproducible and do not disturb other users of torch's RNG.
        with torch.random.fork_rng():
            torch.manual_seed(sampling_seed)
            self._rng_state = torch.random.get_rng_state()

    def _with_own_rng(self, fn):
        with torch.random.fork_rng():
            torch.random.set_rng_state(self._rng_state)
            result = fn()
            self._rng_state = torch.random.get_rng_state()
        return result

    def predict(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        inputs = torch.as_tensor(X, dtype=torch.float32)

        def sample() -> np.ndarray:
            outputs = []
            with torch.no_grad():
                for _ in range(self.predict_samples):
                    with self.optimizer.sampled_params():
                        outputs.append(self.model(inputs).double().numpy())
            return np.stack(outputs)

        samples = self._with_own_rng(sample)
        spread = (
            samples.std(axis=0, ddof=self.std_ddof)
            if self.predict_samples > self.std_ddof
            else np.zeros(samples.shape[1:])
        )
        return samples.mean(axis=0), spread + self.beta

    def train(self, X: np.ndarray, target_mean: np.ndarray, target_std: np.ndarray) -> None:
        inputs = torch.as_tensor(X, dtype=torch.float32)
        targets = torch.as_tensor(target_mean, dtype=torch.float32)

        def update() -> None:
            for _ in range(self.train_samples):
                with self.optimizer.sampled_params(train=True):
                    self.optimizer.zero_grad()
                    loss = torch.nn.functional.mse_loss(self.model(inputs), targets)
                    loss.backward()
            self.optimizer.step()

        self._with_own_rng(update)

    def diagnostics(self) -> dict[str, float]:
        return {}

    def state_members(self) -> dict[str, bytes]:
        buffer = io.BytesIO()
        torch.save(
            {
                "model": self.model.state_dict(),
                "optimizer": self.optimizer.state_dict(),
                "rng": self._rng_state,
            },
            buffer,
        )
        return {"state.pt": buffer.getvalue()}

    def load_state_members(self, members: Mapping[str, bytes]) -> None:
        state = torch.load(io.BytesIO(members["state.pt"]), weights_only=False)
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self._rng_state = state["rng"]
