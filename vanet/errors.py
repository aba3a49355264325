"""The one exception base class of vanet and its user-facing subclasses."""


class VanetError(Exception):
    """Base class of every error vanet raises on purpose.

    The message is one line that names the file, key or value at fault and the reason, so that the
    command-line entry points can print it without a traceback.
    """


class ConfigError(VanetError):
    """A configuration file, key or override is invalid."""


class ParameterError(VanetError, ValueError):
    """An argument of a constructor or a value of a config section is invalid.

    Also a :class:`ValueError`, so that the config loader prefixes the message with the key.
    """


class UsageError(VanetError):
    """A command-line flag is invalid (a value out of range, flags that contradict each other)."""


class OutputError(UsageError):
    """``--out`` names a place vanet may not write a run to (a file, a foreign directory, ...)."""


class ArmError(VanetError):
    """An arm model is built with invalid parameters or asked for something it does not have."""


class CheckpointError(VanetError):
    """A checkpoint file is missing, corrupt or does not match the requested arm or network."""


class ExchangeError(VanetError):
    """Subsystems in other processes stopped answering (a rank died or stalled past the timeout)."""
