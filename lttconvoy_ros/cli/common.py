"""What every command-line tool shares: how errors and Ctrl-C end it."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

from ..core.errors import ConvoyError

EXIT_ERROR = 2       # a ConvoyError: bad input, said in one line
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 1  # the reader of stdout went away


def run_cli(prog: str, body: Callable[[], int]) -> int:
    """Run a tool's body: a :class:`ConvoyError` becomes one line on stderr
    and exit code 2, Ctrl-C exit code 130, a reader that stops reading
    (``| head``) exit code 1 (no traceback for any)."""
    # A tool started in the background of a script inherits SIGINT ignored;
    # sent one (by a supervisor, a test, kill -INT), it still stops cleanly.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return body()
    except ConvoyError as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print(f'{prog}: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # As the Python docs advise for SIGPIPE: point stdout at /dev/null so
        # that the interpreter's own flush at exit does not fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


def command(build_parser: Callable[[], argparse.ArgumentParser],
            run: Callable[[argparse.Namespace], int]) -> Callable[[Sequence[str] | None], int]:
    """A console script's ``main(argv=None)``: parse the arguments, then
    :func:`run_cli` the tool's body under the parser's program name."""
    def main(argv: Sequence[str] | None = None) -> int:
        parser = build_parser()
        args = parser.parse_args(argv)
        return run_cli(parser.prog, lambda: run(args))
    return main


def _markers(tool: str) -> tuple[str, str]:
    return f'<!-- {tool}: begin -->', f'<!-- {tool}: end -->'


def doc_text(path: Path, tool: str) -> str:
    """The text of a doc a tool writes its table into (``--doc``), checked
    before the tool's long run: it must hold the tool's begin and end lines."""
    begin, end = _markers(tool)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConvoyError(f'--doc {path}: {exc.strerror}') from exc
    if begin not in text or end not in text:
        raise ConvoyError(f'--doc {path}: no "{begin}" ... "{end}" lines to write the table between')
    return text


def write_doc(path: Path, tool: str, text: str) -> None:
    """Replace what stands between the tool's lines in ``path`` by ``text``."""
    begin, end = _markers(tool)
    before, rest = doc_text(path, tool).split(begin, 1)
    after = rest.split(end, 1)[1]
    path.write_text(f'{before}{begin}\n{text}\n{end}{after}')


def publish_results(out: Path, name: str, data: Any, table: str, doc: str | None, tool: str) -> None:
    """A measuring tool's results: ``<name>.json`` and ``<name>.md`` in
    ``out``, the table into ``doc`` (between the tool's lines) if given, and
    on the terminal."""
    out.mkdir(parents=True, exist_ok=True)
    (out / f'{name}.json').write_text(json.dumps(data, indent=2))
    (out / f'{name}.md').write_text(table + '\n')
    if doc:
        write_doc(Path(doc), tool, table)
    print(table)
    print(f'\nresults in {out}/{name}.json and {out}/{name}.md')
