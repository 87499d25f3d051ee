"""The shared training loop: one BLAS thread while learning, the user's setting after."""

from __future__ import annotations

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from ba2c import BA2C, BOAC


def _blas_threads() -> list[int]:
    return [info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"]


@pytest.mark.parametrize(
    "make",
    [
        lambda: BA2C("Pendulum-v1", n_envs=4, hidden_sizes=(4,)),
        lambda: BOAC("Pendulum-v1", n_envs=4, block_size=8, buffer_size=32, warmup_steps=8),
    ],
    ids=["BA2C", "BOAC"],
)
def test_learning_runs_blas_on_one_thread_and_restores_the_setting(make):
    if not _blas_threads():
        pytest.skip("NumPy's BLAS is not visible to threadpoolctl here")
    import scipy.linalg.cython_blas  # noqa: F401  (numba's BLAS, loaded by the loop)

    seen: list[list[int]] = []
    model = make()
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        model.learn(16, callback=lambda model, info: seen.append(_blas_threads()))
        after = _blas_threads()
    model.close()
    assert len(before) >= 1 and seen
    assert all(threads == [1] * len(before) for threads in seen)
    assert after == before
