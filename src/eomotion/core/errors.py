"""Errors as values: a bad input that knows which argument it is about.

The library raises :class:`InputError` (a ``ValueError``) for a value outside its range and
:class:`InputTypeError` (a ``TypeError``) for a value of the wrong type. Both carry
``argument``, the name of the argument the input was given as, and say their message with a
*namer*: a function from an argument's name to what the reader calls it. ``str(error)`` uses
the names themselves (``amax must be > 0, got -1``); the command line passes its options
(``--amax must be > 0, got -1``) from a table, per command, without touching the text.

A message names its argument first (``InputError("amax", "must be > 0, got -1")``), or is
given whole (``message=``, for one that names no argument, e.g. a file's path), or as a
function of the namer (``say=``, for one that names several arguments). ``allow`` names the
boolean argument that would permit the refused action (``overwrite``, ``force``): the message
ends with ``(pass overwrite=True)``, or with the command line's ``(use --force)``.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["INPUT_ERRORS", "InputError", "InputTypeError", "Namer"]

Namer = Callable[[str], str]
"""What a reader calls an argument, by its name in the library."""


def _same(name: str) -> str:
    return name


def _pass_true(name: str) -> str:
    return f"pass {name}=True"


class _Input(Exception):
    """A bad input about the argument ``argument``: the common part of the two input errors."""

    argument: str
    allow: str | None

    def __init__(self, argument: str, reason: str | None = None, *, message: str | None = None,
                 say: Callable[[Namer], str] | None = None, allow: str | None = None) -> None:
        if sum(x is not None for x in (reason, message, say)) != 1:
            raise TypeError("give exactly one of reason, message= and say=")
        self.argument = argument
        self.allow = allow
        self._reason = reason
        self._message = message
        self._say = say
        super().__init__(self.message())

    def message(self, name: Namer = _same, *, allow: Namer = _pass_true) -> str:
        """The message with each argument called ``name(argument)``, and the permitting one
        said as ``allow(name(self.allow))`` (default: the library's own words)."""
        if self._say is not None:
            text = self._say(name)
        elif self._message is not None:
            text = self._message
        else:
            reason = str(self._reason)
            text = name(self.argument) + ("" if reason.startswith((":", ",")) else " ") + reason
        return text if self.allow is None else f"{text} ({allow(name(self.allow))})"

    def __reduce__(self) -> tuple[object, tuple[object, ...]]:
        # a worker process's error reaches the parent as its library message (a say= function
        # may not pickle); its argument is kept
        return (_restored, (type(self), self.argument, self.message()))


def _restored(cls: type[_Input], argument: str, text: str) -> _Input:
    return cls(argument, message=text)


class InputError(_Input, ValueError):
    """A value outside what the argument ``argument`` allows (a ``ValueError``).

    Parameters
    ----------
    argument : str
        The argument's name in the call that received the input (``"amax"``).
    reason : str, optional
        What is wrong, after the argument's name (``"must be > 0, got -1"``); a reason that
        starts with ``:`` or ``,`` follows the name without a space.
    message : str, optional
        The whole message instead, when it names no argument (e.g. a file's path).
    say : callable, optional
        The message as a function of a :data:`Namer`, when it names several arguments.
    allow : str, optional
        The boolean argument that would permit what was refused (``"overwrite"``).
    """


class InputTypeError(_Input, TypeError):
    """A value of a type the argument ``argument`` does not take (a ``TypeError``); the
    parameters are :class:`InputError`'s."""


INPUT_ERRORS = (InputError, InputTypeError)
"""The input errors, for ``except INPUT_ERRORS``."""
