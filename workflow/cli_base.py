"""The command lines' parser: every usage error is one line on stderr and exit status 2.

A leaf of the project (it imports no other module of it), with :mod:`workflow.files` and
:mod:`workflow.lammpstrj`: every package may use it.

:class:`OneLineParser` is the argparse parser of ``python -m workflow``,
``python -m analysis``, ``python -m report`` and ``python -m studies``; each says its errors
its own way (``lead`` before the message, ``hint`` after it). Ranges are
checked while parsing, by argparse ``type=`` functions (:func:`at_least`,
:func:`above`) and, for a pair of numbers, the action :class:`IncreasingPair`:
a value out of range is ``"<option> <value>: <rule>"``, a value that is no
number argparse's own ``"argument <option>: invalid int value: 'x'"``.
"""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Callable


class OneLineParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors are ``lead + message + hint`` on one
    line of stderr, exit status 2 (argparse would print the usage too). Its sub-parsers
    say theirs the same way."""

    def __init__(self, *args, lead: str = "error: ", hint: str = "", **kwargs):
        super().__init__(*args, **kwargs)
        self.lead, self.hint = lead, hint

    def error(self, message):
        print(f"{self.lead}{message}{self.hint}", file=sys.stderr)
        raise SystemExit(2)

    def add_subparsers(self, **kwargs):
        kwargs.setdefault("parser_class", functools.partial(type(self), lead=self.lead,
                                                            hint=self.hint))
        return super().add_subparsers(**kwargs)

    def add_argument(self, *args, **kwargs):
        kind = kwargs.get("type")
        if isinstance(kind, Number) and kind.option is None and args:
            kwargs["type"] = kind.named(args[0])  # its message names the option
        return super().add_argument(*args, **kwargs)


class Number:
    """An argparse ``type=``: ``kind(text)``, refused unless ``ok(value)``.

    ``__name__`` is the kind's, so that text that is no number is argparse's
    ``invalid int value``; a number out of range is ``"<option> <value>: <rule>"``
    (``option`` bound by :meth:`OneLineParser.add_argument`).
    """

    def __init__(self, kind: type, ok: Callable, rule: str, option: str | None = None):
        self.kind, self.ok, self.rule, self.option = kind, ok, rule, option
        self.__name__ = kind.__name__

    def named(self, option: str) -> Number:
        return Number(self.kind, self.ok, self.rule, option)

    def __call__(self, text: str):
        value = self.kind(text)
        if not self.ok(value):
            shown = f"{value:g}" if isinstance(value, float) else str(value)
            if self.option is None:
                raise argparse.ArgumentTypeError(f"{shown}: {self.rule}")
            raise argparse.ArgumentError(None, f"{self.option} {shown}: {self.rule}")
        return value

    def __repr__(self) -> str:
        return self.__name__


def at_least(low: int, rule: str | None = None) -> Number:
    """A whole number >= ``low`` (message ``rule``, default ``allowed >= low``)."""
    return Number(int, lambda v: v >= low, rule or f"allowed >= {low}")


def above(low: float, rule: str | None = None) -> Number:
    """A number > ``low`` (message ``rule``, default ``allowed > low``)."""
    return Number(float, lambda v: v > low, rule or f"allowed > {low:g}")


class IncreasingPair(argparse.Action):
    """``nargs=2``: two numbers with ``low <= first < second``, else
    ``"<option> <first> <second>: <rule>"``."""

    def __init__(self, option_strings, dest, low: float = 0.0, rule: str = "", **kwargs):
        super().__init__(option_strings, dest, **kwargs)
        self.low = low
        self.rule = rule or f"need {low:g} <= first < second"

    def __call__(self, parser, namespace, values, option_string=None):
        first, second = values
        if not self.low <= first < second:
            raise argparse.ArgumentError(
                None, f"{option_string} {first:g} {second:g}: {self.rule}")
        setattr(namespace, self.dest, values)
