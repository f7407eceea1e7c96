"""The controller's step runs its BLAS pools on one thread and leaves the caller's thread counts as they were."""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from svgpipe.control.mpc import MpcController
from svgpipe.control.svg import SvgSubsystem
from svgpipe.control.threads import SingleThreaded
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.synth.paper_models import paper_eq14_model
from svgpipe.synth.svg_truth import paper_like_svg_truth
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER


def _counts() -> list[tuple[str, int]]:
    return [(i["filepath"], i["num_threads"]) for i in threadpool_info() if i["user_api"] in ("blas", "openmp")]


def test_limiter_sets_one_thread_inside_and_restores_on_exit_and_on_error() -> None:
    lim = SingleThreaded()
    assert lim.libraries, "numpy's BLAS must be found"
    with threadpool_limits(limits=2, user_api="blas"):
        before = _counts()
        assert any(n == 2 for _, n in before)
        with lim:
            assert all(n == 1 for _, n in _counts())
            with lim:  # nested: still one, and the outer exit restores the caller's
                assert all(n == 1 for _, n in _counts())
            assert all(n == 1 for _, n in _counts())
        assert _counts() == before
        with pytest.raises(RuntimeError), lim:
            raise RuntimeError("boom")
        assert _counts() == before


def test_mpc_step_is_single_threaded_inside_and_leaves_the_callers_settings() -> None:
    gust = paper_eq14_model()
    svg = SvgSubsystem(paper_like_svg_truth(), SVG_SCHEDULING_FILTER, gust.reference)
    ctrl = MpcController(gust, svg, ControllerSettings(horizon=0.1))
    inside: list[list[tuple[str, int]]] = []
    solve = ctrl._qp

    def spy(*args):
        inside.append(_counts())
        return solve(*args)

    ctrl._qp = spy  # type: ignore[method-assign]
    y = {"h": 0.0, "theta": 0.0, "h_dot": 0.0, "theta_dot": 0.0, "dCL": 0.01, "dCM": 0.0}
    with threadpool_limits(limits=2, user_api="blas"):
        before = _counts()
        for n in range(3):
            theta = ctrl.step(y, np.full(ctrl.preview_steps, 2.0 + n))
            assert np.isfinite(theta)
            assert _counts() == before
    assert inside and all(n == 1 for counts in inside for _, n in counts)


class _FakePool:
    """A pool as threadpoolctl's lib controllers show it: user_api, filepath, get/set_num_threads."""

    def __init__(self, user_api: str, threads: int | None, path: str) -> None:
        self.user_api, self.threads, self.filepath, self.sets = user_api, threads, path, []

    def get_num_threads(self) -> int | None:
        return self.threads

    def set_num_threads(self, n: int) -> None:
        self.sets.append(n)
        self.threads = n


def test_which_pools_are_limited_and_which_are_left_alone(monkeypatch) -> None:
    """Module docstring: every BLAS and OpenMP pool loaded at construction runs one thread inside; a pool that
    already has one thread (or reports none) is not touched at all; other APIs are not looked at."""
    import threadpoolctl

    pools = [_FakePool("blas", 4, "/x/libopenblas.so"), _FakePool("openmp", 3, "/x/libgomp.so"),
             _FakePool("blas", 1, "/x/libmkl.so"), _FakePool("openmp", None, "/x/libomp.so"),
             _FakePool("other", 8, "/x/libother.so")]

    class FakeController:
        lib_controllers = pools

    monkeypatch.setattr(threadpoolctl, "ThreadpoolController", FakeController)
    limiter = SingleThreaded()
    assert limiter.libraries == ["/x/libopenblas.so", "/x/libgomp.so", "/x/libmkl.so", "/x/libomp.so"]
    with limiter:
        assert [p.threads for p in pools] == [1, 1, 1, None, 8]
    assert [p.threads for p in pools] == [4, 3, 1, None, 8]
    assert [p.sets for p in pools] == [[1, 4], [1, 3], [], [], []]
