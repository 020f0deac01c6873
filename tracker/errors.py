"""InputError: bad input (a malformed file, a NaN, a wrong shape, a missing frame), said in one line;
InputWarning: input that is used, with something the user should hear about it; first_line: the one line
of another library's exception that such a message quotes.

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


def first_line(error: BaseException) -> str:
    """The first line of the error's message, or its type's name when the message is empty: the reason a
    one-line InputError gives for a library's exception, whose message may run to many lines."""
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__
