"""The run report: matplotlib figures (PNG) and one self-contained HTML page (``report/index.html``).

:func:`svgpipe.report.build.build_report` turns a run's artifacts into the report files;
:func:`svgpipe.report.build.render_run` does the same from a run directory on disk
(``svgpipe report RUN_DIR``) without recomputing anything.
"""
