"""How the command lines report a mistake in what the user gave them: one line, exit status 2.

A ``ValueError``, ``FileNotFoundError`` or ``FileExistsError`` that reaches the top of a command
comes from its input (an option, a scenario file, a policy file, an output path): every check in
the library raises one of them with a message naming the field or the path. The user gets that
message on one line of stderr and exit status 2 (the status argparse and tyro use for bad
arguments); ``--debug`` anywhere on the command line shows the traceback instead. Any other
exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

DEBUG_FLAG = "--debug"
"""The command-line flag that shows the traceback of an input error."""

USAGE_ERROR_STATUS = 2
"""Exit status of a command refused for its input."""


def split_debug_flag(argv: list[str]) -> tuple[list[str], bool]:
    """``argv`` without :data:`DEBUG_FLAG`, and whether it was there."""
    return [arg for arg in argv if arg != DEBUG_FLAG], DEBUG_FLAG in argv


@contextmanager
def input_errors_reported(debug: bool) -> Iterator[None]:
    """Turn an input error raised inside into one line on stderr and ``SystemExit(2)``.

    Args:
        debug: let the exception through instead, with its traceback.
    """
    try:
        yield
    except (ValueError, FileNotFoundError, FileExistsError) as error:
        if debug:
            raise
        message = " ".join(str(error).split()) or type(error).__name__
        print(f"error: {message} (add {DEBUG_FLAG} for the traceback)", file=sys.stderr)
        raise SystemExit(USAGE_ERROR_STATUS) from None
