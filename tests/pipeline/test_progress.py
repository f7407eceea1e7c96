"""The reporter never sends a terminal control sequence from the data (issue 30)."""

from __future__ import annotations

import pytest

from svgpipe.errors import printable
from svgpipe.pipeline.progress import Reporter


def test_control_characters_in_messages_are_escaped(capsys: pytest.CaptureFixture[str]) -> None:
    rep = Reporter(interactive=False)
    rep.warn("ingest", "column 'cl\x1b[2J' of case 'g\x1b]0;title\x07' \x9b")
    rep.info("case \x1b[31mred\r")
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\x07" not in err and "\x9b" not in err and "\r" not in err
    assert "cl\\x1b[2J" in err and "g\\x1b]0;title\\x07" in err and "\\x9b" in err


def test_printable_keeps_text_and_new_lines() -> None:
    assert printable("dC_L' = 6.21 z_K'\n\tok é") == "dC_L' = 6.21 z_K'\n\tok é"
    assert printable("a\x00b\x7f") == "a\\x00b\\x7f"


def test_plural_says_one_warning_and_two_warnings() -> None:
    from svgpipe.pipeline.progress import plural

    assert [plural(n, "warning") for n in (0, 1, 2)] == ["0 warnings", "1 warning", "2 warnings"]
