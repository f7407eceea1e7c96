"""``ident.lpv.core.retain_freed_memory``: freed blocks stay in the process, so a fit's next temporaries reuse pages
already touched (glibc only)."""

from __future__ import annotations

import platform
import resource

import numpy as np
import pytest

from svgpipe.ident.lpv.core import retain_freed_memory


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc's mallopt")
def test_freed_temporaries_are_reused_without_new_page_faults():
    """Four 12 MB temporaries alive at once, then freed, five times over: with glibc's defaults each round maps or
    regrows fresh pages (~10,000 faults in all, measured), with the memory kept almost none."""
    retain_freed_memory()
    retain_freed_memory()  # once per process: a second call changes nothing
    size = 12 << 20

    def work() -> float:
        a, b, c = np.ones(size // 8), np.ones(size // 8), np.ones(size // 8)
        return float((a + b + c).sum())

    work()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(5):
        work()
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
    assert faults < 0.05 * 5 * 4 * size / 4096  # fresh pages: 3072 faults per temporary
