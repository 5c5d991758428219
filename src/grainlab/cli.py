"""Command-line interface: ``grainlab --version``, ``grainlab bench``.

Bad input exits with status 2 and one line naming the option, the value and what is allowed.
"""

from __future__ import annotations

import argparse
import sys

from . import __version__


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2, no usage dump
        sys.stderr.write(f"grainlab: error: {message}\n")
        sys.exit(2)


def _positive_int(name):
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be an integer >= 1") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be an integer >= 1")
        return v
    return parse


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="grainlab", description="DEM simulation of sand in laboratory tests")
    ap.add_argument("--version", action="version", version=f"grainlab {__version__}")
    sub = ap.add_subparsers(dest="command", parser_class=_Parser)
    b = sub.add_parser("bench", help="time the engine on dense confined sphere packings (one JSON line per N)")
    b.add_argument("--n", type=_positive_int("--n"), action="append",
                   help="number of spheres (repeatable; default 1000, 7500, 30000, 100000)")
    b.add_argument("--steps", type=_positive_int("--steps"), default=1000, help="timed steps per N (default 1000)")
    b.add_argument("--threads", type=_positive_int("--threads"), default=None, help="Numba threads (default: all)")
    b.add_argument("--seed", type=int, default=1, help="packing seed (default 1)")
    b.add_argument("--export", metavar="DIR", default=None,
                   help="also write each packing and its law for the peer codes (benchmarks/peers/)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.command is None:
        ap.print_help()
        return 0
    try:
        if args.command == "bench":
            from . import bench

            import numba

            if args.threads is not None and args.threads > numba.config.NUMBA_NUM_THREADS:
                raise ValueError(f"--threads = {args.threads}: must be in [1, {numba.config.NUMBA_NUM_THREADS}]")
            bench.main(args.n or bench.SIZES, args.steps, args.threads, args.seed, args.export)
    except ValueError as e:
        sys.stderr.write(f"grainlab: error: {e}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("grainlab: interrupted\n")
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
