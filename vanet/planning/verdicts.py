"""How runs end, in words: string enums whose members carry one line each."""

from __future__ import annotations

import enum


class Verdict(str, enum.Enum):
    """A string enum whose members read ``NAME = ("value", "one line in words")``.

    The value is what files and configs write; :meth:`describe` is what a person reads.
    """

    words: str

    def __new__(cls, value: str, words: str = "") -> Verdict:
        """The member of ``value``, described by ``words``."""
        member = str.__new__(cls, value)
        member._value_ = value
        member.words = words
        return member

    def describe(self) -> str:
        """One line in words."""
        return self.words
