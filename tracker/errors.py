"""InputError: bad input (a malformed file, a NaN, a wrong shape, a missing frame), said in one line;
InputWarning: input that is used, with something the user should hear about it.

The CLI prints the message of an InputError on one line and exits with code 2; the message names the
file, line or frame. Anything else that escapes is a bug and keeps its traceback. InputWarning goes
through the warnings module, which the CLI prints as one line.
"""

from __future__ import annotations


class InputError(ValueError):
    """Input the program cannot use; str(error) is the whole one-line explanation."""


class InputWarning(UserWarning):
    """Input the program uses but says something about (damaged cache recomputed, rows it ignores), in one
    line; the CLI prints it as a warning."""
