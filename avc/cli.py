"""The ``avc`` command.

Each area of avc contributes its subcommands from a module in
:mod:`avc.commands`; every such module has a ``register(subparsers, common)``
function that adds its parsers (with ``parents=[common]``) and sets
``func`` to a function ``func(args) -> int``.

Errors: a :class:`~avc.errors.UserError` is printed on one line and the
command exits with status 2; a :class:`~avc.errors.NumericalError` exits
with status 3.  No traceback is shown for either.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from avc.errors import NumericalError, UserError, InvalidRequestError

#: Modules that contribute subcommands, in the order they appear in ``--help``.
COMMAND_MODULES = (
    "avc.commands.identify",
    "avc.commands.fem",
    "avc.commands.circuits",
    "avc.commands.control",
    "avc.commands.systems",
    "avc.commands.simulate",
    "avc.commands.tolerance",
    "avc.commands.run",
    "avc.commands.blind",
    "avc.commands.gap",
)


def _common_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--threads", metavar="N", default=None,
        help="BLAS/OpenMP threads inside sparse factorisations and solves (default: 1, or the "
             "environment variable AVC_THREADS; 'default' for the libraries' own choice)")
    common.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a key of the model file (dotted, e.g. section.expansion=TE8); "
             "for commands without a model file, an option of the command (e.g. poles=8). "
             "Repeatable.")
    return common


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one line (exit status 2), like every other bad-input path."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="avc", description="Active vibration control of piezo-laminated structures.")
    from avc import __version__
    parser.add_argument("--version", action="version", version=f"avc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    common = _common_parser()
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub, common)
    return parser


def parse_value(text: str):
    """Parse the VALUE of ``--set KEY=VALUE`` as a TOML value, else as a string.

    >>> parse_value("8"), parse_value("1e-3"), parse_value("[1, 2]"), parse_value("TE8")
    (8, 0.001, [1, 2], 'TE8')
    """
    import tomllib
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def split_overrides(items) -> list[tuple[str, object]]:
    """Split ``["a.b=1", ...]`` into ``[("a.b", 1), ...]``; clear error otherwise."""
    out = []
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise InvalidRequestError(f"expected KEY=VALUE, got {item!r}", key="--set")
        out.append((key, parse_value(value.strip())))
    return out


def apply_option_overrides(args: argparse.Namespace) -> None:
    """For commands without a model file: ``--set name=value`` sets option ``name``."""
    for key, value in split_overrides(args.overrides):
        attr = key.replace("-", "_")
        if attr in ("overrides", "func", "command") or not hasattr(args, attr):
            raise InvalidRequestError(
                "unknown option; this command accepts --set for its own options only",
                key=f"--set {key}")
        setattr(args, attr, value)


def main(argv=None) -> int:
    from avc.threads import limited, set_threads
    parser = build_parser()
    args = parser.parse_args(argv)
    previous = None
    try:
        if args.threads is not None:
            previous = set_threads(args.threads, "--threads")
        with limited():
            code = args.func(args)
    except UserError as exc:
        print(f"avc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except NumericalError as exc:
        print(f"avc {args.command}: numerical error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print(f"avc {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        if args.threads is not None:
            set_threads(previous)
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
