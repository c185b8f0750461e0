"""navgame.bench: the capture-failure benchmark.

=====================  ==============================================================================
module                 job
=====================  ==============================================================================
``config``             :class:`~navgame.bench.config.BenchConfig`, TOML parsing and validation, the
                       packaged suites (``suites/*.toml``), the config keys (docstring)
``sweep``              the resumable driver :func:`run_sweep`; the modes, the output files and their
                       columns (docstring)
``chunks``             the units of work (grid chunks, critical-ratio chunks) and running one
``critical``           per-start critical ratios by batched bisection
``critical_stats``     their capture curve (DKW band), median threshold and comparison with a grid fit
``robust``             the robust threshold: per controller and scenario, the largest over the adversaries
``executors``          where chunks run: this process, a local process pool, Ray (``ray_backend``)
``tables``             the CSV columns, summary and threshold tables, the failure decomposition
``stats``              Wilson intervals, the threshold fit and its (cluster) bootstrap interval
``report``             ``report.md`` and the thresholds as terminal text
``files``              atomic writes; reading an output DIR back
=====================  ==============================================================================

The plots are :mod:`navgame.viz.bench_plots`; ``navgame bench`` and ``navgame plot`` (:mod:`navgame.cli`)
run the sweep, the plots and the report.
"""
