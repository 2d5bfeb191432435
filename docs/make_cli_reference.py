"""Write docs/cli.md, the CLI reference, from ``mmqp.cli.build_parser()``.

The Sphinx build runs this (docs/conf.py), so the page cannot go stale; by hand::

    python docs/make_cli_reference.py          # writes docs/cli.md
    python docs/make_cli_reference.py --check  # exit 1 if docs/cli.md differs
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from mmqp.cli import build_parser

OUTPUT = Path(__file__).with_name("cli.md")
#: Help text width in columns: fixed, so the page does not depend on the terminal.
WIDTH = 80

HEADER = """\
# Command-line reference

Generated from `mmqp.cli.build_parser()` by `docs/make_cli_reference.py` at every Sphinx
build: do not edit by hand.

Exit codes: 0 success; 1 the run failed (its verdict, with the reasons printed); 2 bad
input (a file, key, value or option, an unreachable start pose included); 3 the environment
lacks something (no display, no renderer, a missing package), with one line naming it and
how to get it.
"""


@contextmanager
def _plain_terminal() -> Iterator[None]:
    """A fixed width and no colour (Python ≥ 3.14 colours help on a terminal)."""
    saved = {key: os.environ.get(key) for key in ("COLUMNS", "NO_COLOR", "FORCE_COLOR")}
    os.environ["COLUMNS"] = str(WIDTH)
    os.environ["NO_COLOR"] = "1"
    os.environ.pop("FORCE_COLOR", None)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The parser's subcommands by name, in the order they were added."""
    found: dict[str, argparse.ArgumentParser] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            found.update(action.choices)
    return found


def _summaries(parser: argparse.ArgumentParser) -> dict[str, str]:
    """The one-line ``help=`` of each subcommand (shown in the top-level help)."""
    found: dict[str, str] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            found.update({sub.dest: sub.help or "" for sub in action._choices_actions})
    return found


def _help(parser: argparse.ArgumentParser) -> str:
    if hasattr(parser, "color"):  # Python ≥ 3.14
        parser.color = False
    return parser.format_help().rstrip()


def render(parser: argparse.ArgumentParser | None = None) -> str:
    """The Markdown page: the top-level help, then one section per subcommand."""
    parser = parser or build_parser()
    with _plain_terminal():
        parts = [HEADER, f"## `{parser.prog}`\n", f"```text\n{_help(parser)}\n```\n"]
        summaries = _summaries(parser)
        for name, sub in subcommands(parser).items():
            summary = summaries.get(name, "")
            parts.append(f"## `{parser.prog} {name}`\n")
            if summary:
                parts.append(f"{summary[0].upper()}{summary[1:]}.\n")
            parts.append(f"```text\n{_help(sub)}\n```\n")
    return "\n".join(parts)


def write(path: Path = OUTPUT) -> bool:
    """Write the page if its content changed (keeps Sphinx's incremental build); True if so."""
    text = render()
    if path.is_file() and path.read_text(encoding="utf-8") == text:
        return False
    path.write_text(text, encoding="utf-8")
    return True


def main(argv: list[str] | None = None) -> int:
    """Write docs/cli.md, or with ``--check`` report whether it is stale."""
    cli = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    cli.add_argument("--check", action="store_true", help="exit 1 if docs/cli.md is stale")
    args = cli.parse_args(argv)
    if args.check:
        stale = not OUTPUT.is_file() or OUTPUT.read_text(encoding="utf-8") != render()
        print(f"{OUTPUT} is {'stale' if stale else 'up to date'}")
        return 1 if stale else 0
    print(f"{'wrote' if write() else 'unchanged'} {OUTPUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
