"""The command line: ``grainlab COMMAND ...`` (:func:`main`, :func:`entry`)."""

from grainlab.cli.commands import build_parser, entry, main

__all__ = ["build_parser", "entry", "main"]
