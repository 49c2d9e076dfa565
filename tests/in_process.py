"""The ``lfsmc`` command run in the test's own process, as the tests of refusals and bounds
call it: the exit code, and stderr, which must be one line at most, with no traceback and no
library warning."""

from __future__ import annotations

from typing import Any

import pytest

from lfsmc.cli import main


def cli(capsys: pytest.CaptureFixture, *args: Any) -> tuple[int, str]:
    """main() in this process: (exit code, stderr), which must be one line at most."""
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Warning" not in err and err.count("\n") <= 1, err
    return code, err
