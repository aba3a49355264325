"""The one exception base class of vanet and its user-facing subclasses."""


class VanetError(Exception):
    """Base class of every error vanet raises on purpose.

    The message is one line that names the file, key or value at fault and the reason, so that the
    command-line entry points can print it without a traceback.
    """


class ConfigError(VanetError):
    """A configuration file, key or override is invalid."""


class UsageError(VanetError):
    """A command-line flag is invalid (a value out of range, flags that contradict each other)."""


class OptionError(UsageError):
    """A value given for one of a run's options is refused.

    :attr:`option` names the option as the library calls it (``out``, ``override``, ``nproc``,
    ``only``), :attr:`value` is the value as given (may be empty) and :attr:`reason` says why.
    ``str()`` reads ``<option> <value>: <reason>``; the command line names its flag instead
    (:meth:`worded`, :func:`vanet.app.commands.flags.flag_message`).
    """

    def __init__(self, option: str, value: str, reason: str):
        self.option = option
        self.value = value
        self.reason = reason
        super().__init__(self.worded())

    def worded(self, name: str | None = None) -> str:
        """The one line with the option called ``name`` (default: the library's name)."""
        name = self.option if name is None else name
        return f"{name} {self.value}: {self.reason}" if self.value else f"{name}: {self.reason}"


class OutputError(OptionError):
    """A place vanet may not write a run to (a file, a foreign directory, ...): option ``out``.

    Args:
        place: The place as given (a path, or its repr where it cannot be printed).
        reason: Why.
    """

    def __init__(self, place: object, reason: str):
        super().__init__("out", str(place), reason)


class OverrideError(OptionError, ConfigError):
    """A ``key=value`` override of a config is malformed: option ``override``, the item as given."""

    def __init__(self, item: str, reason: str):
        super().__init__("override", item, reason)


class ArmError(VanetError):
    """An arm model is built with invalid parameters or asked for something it does not have."""


class CheckpointError(VanetError):
    """A checkpoint file is missing, corrupt or does not match the requested arm or network."""


class ExchangeError(VanetError):
    """Subsystems in other processes stopped answering (a rank died or stalled past the timeout)."""


class ArgumentError(VanetError):
    """An object was built with an invalid argument: :attr:`argument` names it, :attr:`reason` says why.

    ``str()`` is the object's own one-line message; the config layer, which knows the key the
    argument came from, reports ``<key>.<argument>: <reason>`` instead.

    Args:
        message: The whole message, e.g. ``link length must be > 0, got 0.0``.
        argument: The constructor argument at fault, e.g. ``length``.
        reason: Why, e.g. ``must be > 0, got 0.0``.
    """

    def __init__(self, message: str, argument: str, reason: str):
        super().__init__(message)
        self.argument = argument
        self.reason = reason


class ArmArgumentError(ArgumentError, ArmError):
    """An arm, one of its links or its plant was built with an invalid argument."""


class ParameterError(ArgumentError, ValueError):
    """An :class:`ArgumentError` whose message reads ``<argument>: <reason>``.

    Also a :class:`ValueError`, so that the config loader prefixes the message with the key.
    """

    def __init__(self, message: str):
        argument, _, reason = message.partition(": ")
        super().__init__(message, argument, reason)
