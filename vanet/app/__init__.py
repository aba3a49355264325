"""The application over the library: configs, one recipe per command, the command line, the report.

Layers (``docs/architecture.md``): :mod:`vanet.app.cli` and :mod:`vanet.app.commands` (arguments,
printing, exit codes) over :mod:`vanet.app.recipes` and :mod:`vanet.app.reproduce` (a validated
config becomes library objects, runs, and writes its run directory) over :mod:`vanet.app.config`
(YAML into frozen dataclasses). Nothing in the library imports this package.
"""
