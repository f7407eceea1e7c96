"""``svgpipe`` / ``python -m svgpipe``: the command line.

A plain ``svgpipe run CONFIG [-q]`` with nothing to do is answered from file hashes before the command-line
framework is imported (:mod:`svgpipe.pipeline.fastpath`): a no-op rerun is the most common command in a
Makefile. Anything else, or any doubt, goes to :mod:`svgpipe.cli`.
"""

from __future__ import annotations

import os
import sys

# BLAS on one thread: svgpipe's linear algebra is thousands of small products, for which OpenBLAS threads only
# add overhead (an SVD of a 200 x 100 Hankel matrix took 4.4 s instead of 0.01 s on 2 busy cores), and
# results must not depend on the thread count. Parallel work goes through the executor (processes, dask),
# whose workers inherit this. Set before numpy is imported; a value the user set wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def _plain_rerun(args: list[str]) -> bool:
    return (len(args) in (2, 3) and args[0] == "run" and not args[1].startswith("-")
            and set(args[2:]) <= {"-q", "--quiet"})


def main() -> None:
    args = sys.argv[1:]
    if _plain_rerun(args):
        from svgpipe.pipeline.fastpath import say_nothing_to_do, start_data_hash

        data_hash = start_data_hash(args[1], keep=True)  # kept for svgpipe.cli's run if there is work to do
        if say_nothing_to_do(args[1], quiet=len(args) == 3, data_hash=data_hash):  # any doubt is "no": the CLI decides
            return
    from svgpipe.cli import app

    app(prog_name="svgpipe")


if __name__ == "__main__":
    main()
