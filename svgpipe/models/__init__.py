"""The exported models: their file schemas, the loaded-model objects and the equations in the paper's notation.

- :mod:`svgpipe.models.gust_file`: the SINDYc gust-model file (``svgpipe.sindyc/1``);
- :mod:`svgpipe.models.lpv_file`: the LPV SVG-model file (``svgpipe.lpv/1``);
- :mod:`svgpipe.models.loaded`: :func:`~svgpipe.models.loaded.load_model` (``svgpipe.load_model``) and the
  loaded objects with ``simulate``, ``equations`` and ``to_statespace``;
- :mod:`svgpipe.models.simulate`, :mod:`svgpipe.models.statespace`, :mod:`svgpipe.models.equations`: what
  those methods are built from.

Import the submodules directly; this package imports nothing, so that ``import svgpipe.models`` stays cheap.
"""
