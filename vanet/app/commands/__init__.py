"""One module per ``vanet`` subcommand (see :mod:`vanet.app.cli`)."""
