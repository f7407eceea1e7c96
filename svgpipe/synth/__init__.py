"""svgpipe.synth: synthetic CFD-like datasets with a known ground truth (``svgpipe synth``).

- :mod:`svgpipe.synth.design`: the case design (paper Table 4 gusts, SVG schedules, a steady case);
- :mod:`svgpipe.synth.truth`: the truth (SINDYc gust model or potential flow, plus an LPV SVG model)
  and its clean simulation;
- :mod:`svgpipe.synth.potential`: the potential-flow truth coupled with Eq. 1;
- :mod:`svgpipe.synth.generate`: :func:`synthesize`, which writes the dataset.

Import the submodules directly (``from svgpipe.synth.generate import synthesize``); this package
imports nothing so that ``import svgpipe.synth`` stays cheap.
"""
