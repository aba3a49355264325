"""One module per ``vanet`` subcommand (see :mod:`vanet.cli`)."""
