"""The ``avc`` command.

Each area of avc contributes its subcommands from a module in
:mod:`avc.commands`; every such module has a ``register(subparsers, common)``
function that adds its parsers (with ``parents=[common]``) and sets
``func`` to a function ``func(args) -> int``.

Errors: a :class:`~avc.errors.UserError` is printed on one line and the
command exits with status 2; a :class:`~avc.errors.NumericalError` exits
with status 3.  No traceback is shown for either.  A file that cannot be
read or written (an :class:`OSError` that a command did not turn into a
user error) and a request larger than the memory exit with status 2 too.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from avc.errors import InvalidRequestError, NumericalError, UserError, excerpt, one_line

#: a negative number, or a comma-separated list starting with one (``-1e-9``, ``-1e-6,1e-3``):
#: an option's value, not an option name
_NUMBER = r"(?:(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?|inf|infinity|nan)"
_NEGATIVE = re.compile(rf"^-{_NUMBER}(?:,\s*[-+]?{_NUMBER})*$", re.IGNORECASE)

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
        help=_SET_HELP["model"])
    return common


#: ``--set`` help by what the command reads (its positional argument); see :func:`_set_help`.
_SET_HELP = {
    "model": "override a key of the model file (dotted, e.g. section.expansion=TE8). Repeatable.",
    "system": "a model file as SYSTEM: override one of its keys (dotted, e.g. section.expansion=TE8); "
              "a fit or FRF file: set an option of this command instead (e.g. gain=-1). Repeatable.",
    "options": "set an option of this command by its name (e.g. {example}), as the option itself "
               "would. Repeatable.",
}
_SET_EXAMPLE = {"fit": "poles=8", "spice": "node=out", "blind": "cases=10"}


def _set_help(parser, name: str) -> None:
    """Give a subcommand its own ``--set`` help: the shared action of the common parser is
    replaced by a copy whose help fits what the command reads."""
    import copy
    for i, action in enumerate(parser._actions):
        if action.dest != "overrides":
            continue
        pos = {a.dest for a in parser._actions if not a.option_strings}
        kind = "model" if "model" in pos else "system" if "system" in pos else "options"
        own = copy.copy(action)
        own.help = _SET_HELP[kind].format(example=_SET_EXAMPLE.get(name, "kp=1.5"))
        parser._actions[i] = own
        for opt in own.option_strings:
            parser._option_string_actions[opt] = own
        for group in parser._action_groups:
            group._group_actions[:] = [own if a is action else a for a in group._group_actions]


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one line (exit status 2), like every other bad-input path, and
    which takes ``-1e-9`` or ``-1e-6,1e-3`` as a value."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE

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
    _remember_parsers(parser)
    return parser


def subcommands(parser, prefix=()):
    """``(name words, parser)`` of every subcommand of ``parser``, depth first
    (``(("netlist", "pd"), <parser>)``)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield prefix + (name,), sub
                yield from subcommands(sub, prefix + (name,))


def _remember_parsers(parser):
    """Each subcommand's parser as the default ``_parser``: ``--set name=value`` converts and
    checks ``value`` as that parser's option ``--name`` would (:func:`apply_option_overrides`);
    its own ``--set`` help (:func:`_set_help`); every default stated (:func:`_state_defaults`)."""
    for words, sub in subcommands(parser):
        sub.set_defaults(_parser=sub)
        _set_help(sub, words[0])
        _state_defaults(sub)


def _state_defaults(parser):
    """An option whose help does not state its default (a value, not None or off) gets
    ``(default: VALUE)`` appended, so that ``--help`` states every default."""
    for action in parser._actions:
        if action.option_strings and action.help not in (None, argparse.SUPPRESS) \
                and action.default not in (None, False, [], argparse.SUPPRESS) and "default" not in action.help:
            action.help += " (default: %(default)s)"


def parse_value(text: str):
    """Parse the VALUE of ``--set KEY=VALUE`` as a TOML value, else as a string.

    >>> parse_value("8"), parse_value("1e-3"), parse_value("[1, 2]"), parse_value("TE8")
    (8, 0.001, [1, 2], 'TE8')
    """
    import tomllib
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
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
    """For commands without a model file: ``--set name=value`` sets option ``name``.

    The value is converted and checked as the option itself would be (its type and choices), so
    ``--set gain=abc`` is refused as ``--gain abc`` is.
    """
    from avc.commands import _Deprecated
    actions = {}
    for a in getattr(args, "_parser", argparse.ArgumentParser())._actions:
        if a.dest not in actions or isinstance(actions[a.dest], _Deprecated):   # the current spelling's unit
            actions[a.dest] = a
    for item, (key, value) in zip(args.overrides, split_overrides(args.overrides)):
        attr = key.replace("-", "_")
        if attr in ("overrides", "func", "command", "_parser") or not hasattr(args, attr):
            raise InvalidRequestError(
                "unknown option; this command accepts --set for its own options only",
                key=f"--set {key}")
        action = actions.get(attr)
        if action is not None:
            value = _option_value(action, item.partition("=")[2].strip(), value, key)
        setattr(args, attr, value)


def _option_value(action, text, parsed, key):
    """``text`` converted as ``--key text`` would be by argparse."""
    where = f"--set {key}"
    if action.nargs == 0:                      # a flag: true or false
        if not isinstance(parsed, bool):
            raise InvalidRequestError(f"expected true or false, got {excerpt(text)}", key=where)
        return parsed
    if not isinstance(action, argparse._StoreAction):
        raise InvalidRequestError("this option cannot be set with --set; give it as an option",
                                  key=where)
    value = text
    if action.type is not None:
        try:
            value = action.type(text)
        except (argparse.ArgumentTypeError, TypeError, ValueError) as exc:
            raise InvalidRequestError(str(exc) if isinstance(exc, argparse.ArgumentTypeError)
                                      else f"invalid value {excerpt(text)}", key=where) from None
    if action.choices is not None and value not in action.choices:
        raise InvalidRequestError(f"expected one of {', '.join(map(str, action.choices))}, got "
                                  f"{excerpt(text)}", key=where)
    return value


def _numerical(exc) -> bool:
    """An arithmetic failure (overflow, division by zero) or numpy's LinAlgError."""
    linalg = getattr(sys.modules.get("numpy.linalg"), "LinAlgError", ())
    return isinstance(exc, (ArithmeticError, linalg))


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
        print(f"avc {args.command}: numerical error: {one_line(exc)}", file=sys.stderr)
        return 3
    except OSError as exc:                   # a path no command check caught: still one line
        where = f"{exc.filename}: " if exc.filename else ""
        print(one_line(f"avc {args.command}: error: {where}{exc.strerror or exc}"), file=sys.stderr)
        return 2
    except MemoryError:
        print(f"avc {args.command}: error: not enough memory for this request (see the limits "
              "in docs/limits.md)", file=sys.stderr)
        return 2
    except Exception as exc:                 # an overflow or a singular matrix deep in a library
        if not _numerical(exc):
            raise
        print(one_line(f"avc {args.command}: numerical error: {type(exc).__name__}: {exc}"),
              file=sys.stderr)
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
