"""The table of commands: each command's name, help, the builder of its arguments and its handler, or, for
a command family (``grainlab shape``), the table of its subcommands. The parser is built from the table
(:func:`add_commands`) and a parsed command line is run by the handler the table gave it (:func:`handler`)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Callable

HANDLER = "_handler"  # the attribute of the parsed arguments that holds the handler of the command given


@dataclass(frozen=True)
class Command:
    help: str
    build: Callable[[argparse.ArgumentParser], None] | None = None  # adds the command's arguments
    run: Callable[[argparse.Namespace], int] | None = None  # does the command; returns the exit status
    sub: dict[str, Command] | None = None  # a family: its subcommands (one of them is required)


def add_commands(subparsers, table: dict[str, Command]) -> None:
    """A parser in ``subparsers`` for each command of ``table``, with its arguments and its handler."""
    for name, command in table.items():
        p = subparsers.add_parser(name, help=command.help)
        if command.build is not None:
            command.build(p)
        if command.sub is not None:
            add_commands(p.add_subparsers(dest=f"{name}_command", metavar="{" + ",".join(command.sub) + "}",
                                          required=True), command.sub)
        else:
            p.set_defaults(**{HANDLER: command.run})


def handler(args: argparse.Namespace) -> Callable[[argparse.Namespace], int]:
    """The handler of the command of ``args`` (parsed by a parser built with :func:`add_commands`)."""
    return getattr(args, HANDLER)
