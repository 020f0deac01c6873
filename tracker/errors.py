"""InputError: bad input (a malformed file, a NaN, a wrong shape, a missing frame), said in one line.

The CLI prints the message of an InputError on one line and exits with code 2; the message names the
file, line or frame. Anything else that escapes is a bug and keeps its traceback.
"""

from __future__ import annotations


class InputError(ValueError):
    """Input the program cannot use; str(error) is the whole one-line explanation."""
