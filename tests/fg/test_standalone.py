"""``ba2c.fg`` is a library of its own: importing it loads neither the agent nor Gymnasium
or PyTorch (checked in a fresh interpreter, since this test session has them loaded)."""

from __future__ import annotations

import subprocess
import sys


def test_import_ba2c_fg_loads_no_rl_dependencies():
    code = (
        "import sys, ba2c.fg\n"
        "print(sorted(m for m in ('gymnasium', 'torch', 'ba2c.agent', 'ba2c.approximators')"
        " if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"


def test_the_agent_names_still_import_from_the_package():
    import pytest

    import ba2c
    from ba2c.agent import BA2C, BA2CConfig

    assert ba2c.BA2C is BA2C and ba2c.BA2CConfig is BA2CConfig
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        ba2c.nothing  # noqa: B018
