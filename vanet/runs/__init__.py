"""The composition layer: a validated config becomes library objects, runs, and writes its run.

One module per command -- :mod:`~vanet.runs.train`, :mod:`~vanet.runs.generate`,
:mod:`~vanet.runs.control` (each with its config schema and its ``run``-style entry point) and
:mod:`~vanet.runs.info` -- and :mod:`~vanet.runs.common`, what they share. The command line
(:mod:`vanet.commands`), ``vanet reproduce``, the notebooks, the benchmarks and the tests build
their runs here; the library below knows no config classes. See ``docs/architecture.md``.
"""
