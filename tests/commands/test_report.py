"""``svgpipe report RUN_DIR``: the report stage rerun through the runner; clear errors otherwise."""

from __future__ import annotations

from pathlib import Path

import pytest

from svgpipe.commands.report import rerender_report
from svgpipe.config import load_config
from svgpipe.errors import InputError
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner


def test_not_a_run_directory(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not a svgpipe run directory"):
        rerender_report(tmp_path)


def test_errors_name_what_is_wrong(toy: Path) -> None:
    Runner(load_config(toy / "toy.yaml"), Reporter(quiet=True)).run()
    run = toy / "runs" / "toy"
    with pytest.raises(InputError, match="pipeline 'toy' has no report stage"):
        rerender_report(run)
    (toy / "toy.yaml").rename(toy / "moved.yaml")
    with pytest.raises(InputError, match="is not there any more"):
        rerender_report(run)
