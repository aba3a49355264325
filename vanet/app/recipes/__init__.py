"""The composition layer: a validated config becomes library objects, runs, and writes its run.

One module per command -- :mod:`~vanet.app.recipes.train_recipe`, :mod:`~vanet.app.recipes.generate_recipe`,
:mod:`~vanet.app.recipes.control_recipe` (each with its config schema and its ``run``-style entry point) and
:mod:`~vanet.app.recipes.info_recipe` -- and :mod:`~vanet.app.recipes.named_network`, what they share. The command line
(:mod:`vanet.app.commands`), ``vanet reproduce``, the notebooks, the benchmarks and the tests build
their runs here; the library below knows no config classes. See ``docs/architecture.md``.
"""
