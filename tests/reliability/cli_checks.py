"""The user-error standard of the CLI, checked by the reliability tests.

Imported by test_bad_input.py and test_plugin_faults.py
(``from cli_checks import user_error``).
"""

from __future__ import annotations

import os
from pathlib import Path

from walkswap.io.atomic import TMP_MARK


def user_error(code, capsys, *names, output=None) -> str:
    """Assert the one-line user-error standard; return the line.

    Exit status 2, one line on stderr starting ``walkswap: error: ``, no
    traceback, every one of ``names`` in it; with ``output``, that file was
    not written and no temporary file is left beside it.
    """
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("walkswap: error: "), line
    for n in names:
        assert str(n) in line, f"{n!r} not named in: {line}"
    assert code == 2, line
    if output is not None:
        output = Path(output)
        assert not output.exists(), f"{output} was written"
        if output.parent.is_dir():
            left = [p for p in os.listdir(output.parent) if TMP_MARK in p]
            assert not left, f"temporary files left: {left}"
    return line
