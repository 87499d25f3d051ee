"""The two paths of an error of the ``ba2c`` command: a user's mistake (a
:class:`~ba2c.errors.UsageError`, or what the system says of a full disk or a read-only
folder) is one line naming the problem and the fix, exit code 2; anything else, a plain
``ValueError``, ``RuntimeError`` or ``OSError`` included, is a bug: exit code 1, its
traceback in a log file the message names, and ``--debug`` shows it."""

from __future__ import annotations

import errno
import re
from pathlib import Path

import pytest

import ba2c.files
import ba2c.training
from ba2c import BA2C
from ba2c.agent.config import BA2CConfig
from ba2c.cli import main
from ba2c.errors import (
    ExistingRunError,
    MissingDependencyError,
    MissingFileError,
    UnreachableError,
    UsageError,
)

TINY = ["--n-envs", "4", "--steps", "16", "--pre-execution-factor", "1", "--no-progress"]


def _log_of(err: str) -> Path:
    found = re.search(r"the traceback is in (\S+);", err)
    assert found, err
    return Path(found.group(1))


@pytest.mark.parametrize(
    "error",
    [
        ValueError("a bug's value"),
        RuntimeError("a bug's state"),
        OSError(errno.EINVAL, "Invalid argument"),
        KeyError("a bug's key"),
    ],
    ids=["ValueError", "RuntimeError", "OSError", "KeyError"],
)
def test_a_bug_takes_the_bug_path(monkeypatch, capsys, error):
    def broken(*args, **kwargs):
        raise error

    monkeypatch.setattr(ba2c.training, "train", broken)
    assert main(["train"]) == 1
    err = capsys.readouterr().err
    assert f"ba2c train: internal error: {type(error).__name__}" in err
    assert "Please report it" in err and err.count("\n") == 1
    log = _log_of(err)
    text = log.read_text()
    assert text.startswith("Traceback") and "in broken" in text
    log.unlink()
    with pytest.raises(type(error)):
        main(["train", "--debug"])


def test_a_usage_error_is_one_line_with_exit_code_2(monkeypatch, capsys):
    def refused(*args, **kwargs):
        raise UsageError("--thing 3: must be\n  small; give --thing 1")

    monkeypatch.setattr(ba2c.training, "train", refused)
    assert main(["train"]) == 2
    assert (
        capsys.readouterr().err == "ba2c train: error: --thing 3: must be small; give --thing 1\n"
    )
    with pytest.raises(UsageError):
        main(["train", "--debug"])


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        ([*TINY, "--gamma", "2"], "config field gamma=2.0 is invalid"),
        ([*TINY, "--env", "NoSuchEnv-v1"], "cannot create environment 'NoSuchEnv-v1'"),
        (["--resume", "no/such/run"], "--resume no/such/run: no such folder"),
    ],
)
def test_real_mistakes_are_usage_errors(tmp_path, monkeypatch, capsys, flags, message):
    monkeypatch.chdir(tmp_path)
    assert main(["train", *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "internal error" not in err


def test_usage_errors_are_still_the_builtin_kinds():
    """Code that catches ``ValueError`` (or ``FileNotFoundError``, ``ImportError``...)
    keeps working: config validation is a ``ValueError`` and a ``UsageError``."""
    with pytest.raises(ValueError, match="gamma") as caught:
        BA2CConfig(gamma=2.0).validate()
    assert isinstance(caught.value, UsageError)
    assert issubclass(MissingFileError, FileNotFoundError)
    assert issubclass(ExistingRunError, FileExistsError)
    assert issubclass(MissingDependencyError, ImportError)
    assert issubclass(UnreachableError, ConnectionError)
    assert all(
        issubclass(kind, ValueError)
        for kind in (MissingFileError, ExistingRunError, MissingDependencyError)
    )


def _full_disk(monkeypatch) -> None:
    """Every atomic write finds the disk full when it flushes (as a full disk does)."""

    def fsync(descriptor):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(ba2c.files.os, "fsync", fsync)


def test_a_full_disk_names_the_file_and_the_fix(tmp_path, monkeypatch, capsys):
    _full_disk(monkeypatch)
    runs = tmp_path / "runs"
    assert main(["train", *TINY, "--runs-dir", str(runs), "--name", "r"]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"ba2c train: error: No space left on device: {runs / 'r' / 'config.json'}; free space "
        "on that disk (or choose a folder on another one) and run again; a run continues from "
        "its last checkpoint with 'ba2c train --resume'\n"
    )
    assert not list((runs / "r").glob(".*tmp*"))  # no half-written temp file left


def test_save_on_a_full_disk_names_the_file(tmp_path, monkeypatch):
    model = BA2C("Pendulum-v1", config=BA2CConfig(n_envs=2, pre_execution_factor=1))
    _full_disk(monkeypatch)
    with pytest.raises(OSError, match="No space left on device") as caught:
        model.save(tmp_path / "model.zip")
    assert caught.value.errno == errno.ENOSPC
    assert caught.value.filename == str(tmp_path / "model.zip")
    assert not list(tmp_path.iterdir())
