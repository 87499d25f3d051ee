"""Keep MuJoCo's own messages out of the user's way.

Every ``gym.make`` of a MuJoCo v5 environment compiles its model, and MuJoCo warns, once per
compiled model, that the ``settotalmass`` attribute of Gymnasium's XML files is deprecated:
256 identical lines for a batch of 256 environments, plus a ``MUJOCO_LOG.TXT`` in the
current folder (MuJoCo's default warning handler writes one). :func:`quiet_mujoco` installs,
once per process, a warning handler that drops only that deprecation (the user cannot act
on Gymnasium's files) and prints every other MuJoCo warning to stderr, once per distinct
text; nothing is written to the current folder. A handler the user installed is kept.
"""

from __future__ import annotations

import sys

#: Start of the MuJoCo warning about Gymnasium's XML files that is dropped.
SETTOTALMASS_WARNING = "compiler attribute 'settotalmass' is deprecated"

_installed = False
_shown: set[str] = set()


def _handle_warning(message: str) -> None:
    text = message.strip()
    if text.startswith(SETTOTALMASS_WARNING) or text in _shown:
        return
    _shown.add(text)
    print(f"MuJoCo warning: {text}", file=sys.stderr)


def quiet_mujoco() -> bool:
    """Install the warning handler (once); returns whether ba2c's handler is in place."""
    global _installed
    if _installed:
        return True
    try:
        import mujoco
    except ImportError:
        return False
    setter = getattr(mujoco, "set_mju_user_warning", None)
    getter = getattr(mujoco, "get_mju_user_warning", None)
    if setter is None or (getter is not None and getter() not in (None, _handle_warning)):
        return False
    setter(_handle_warning)
    _installed = True
    return True
