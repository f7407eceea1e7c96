"""The in-memory stage context of tests and notebooks (svgpipe.pipeline.testing.FakeContext)."""

from __future__ import annotations

from svgpipe.pipeline.testing import FakeContext


def test_it_collects_warnings_notes_and_the_labels_of_what_it_maps_and_shows():
    ctx = FakeContext({"seed": 3})
    ctx.warn("w")
    ctx.note("k", 1)
    assert ctx.map(lambda x: x * 2, [1, 2], label="doubles") == [2, 4]
    assert list(ctx.progress(iter("ab"), total=2, label="letters")) == ["a", "b"]
    assert list(ctx.progress([3])) == [3]
    assert (ctx.globals, ctx.warnings, ctx.notes) == ({"seed": 3}, ["w"], {"k": 1})
    assert ctx.mapped == ["doubles"] and ctx.shown == [("letters", 2), ("", None)]
    assert FakeContext().globals == {}
