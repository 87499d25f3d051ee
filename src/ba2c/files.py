"""Writing files safely: a crash, a kill or a full disk leaves the old file or the new one,
never half of one.

Every file ba2c writes (models, checkpoints, run folders, reports, videos) goes through
:func:`atomic_path`: the content is written to a uniquely named temp file in the target's
own folder (so the final rename stays on one file system), flushed and fsynced, renamed
over the target, and the folder is fsynced so that the rename itself survives a power
loss. If anything fails, the temp file is removed and the old file is untouched.
NumPy and the standard library only: ``ba2c.fg`` uses it too.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path


def fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (a no-op where folders cannot be opened)."""
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temp path beside ``path`` to write to; on success it replaces ``path``.

    The temp file keeps ``path``'s suffix (writers such as matplotlib and imageio choose
    the format by it) and gets the permissions a new file would get (umask).
    """
    path = Path(path)
    try:
        descriptor, name = tempfile.mkstemp(
            prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent
        )
    except OSError as error:
        raise _naming(error, path) from error
    os.close(descriptor)
    temp = Path(name)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temp, 0o666 & ~umask)
        yield temp
        with open(temp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(temp, path)
    except OSError as error:
        temp.unlink(missing_ok=True)
        if error.filename is None or str(error.filename) == str(temp):
            raise _naming(error, path) from error
        raise
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    fsync_folder(path.parent)


def _naming(error: OSError, path: Path) -> OSError:
    """``error`` naming the file that was being written (a full disk's error names none,
    or only the temp file): the same kind of OSError, with ``path`` as its filename."""
    if error.errno is None:
        return error
    return OSError(error.errno, error.strerror or str(error), str(path))


def write_atomically(path: str | os.PathLike[str], data: bytes | str) -> Path:
    """Write ``data`` (bytes, or text as UTF-8) to ``path`` atomically; returns the path."""
    payload = data.encode() if isinstance(data, str) else data
    with atomic_path(path) as temp:
        temp.write_bytes(payload)
    return Path(path)


@contextlib.contextmanager
def atomic_text(path: str | os.PathLike[str], newline: str | None = None) -> Iterator:
    """An open text file whose content replaces ``path`` atomically when the block ends
    without an error (for ``csv`` writers: ``newline=""``)."""
    with atomic_path(path) as temp, open(temp, "w", newline=newline, encoding="utf-8") as handle:
        yield handle
