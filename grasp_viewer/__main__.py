"""The `grasp-viewer` executable (also `python -m grasp_viewer`): starts the CLI so that Ctrl-C while it
is still being imported (Typer, numpy, the tracker; the command's own modules are imported in
`cli.main`, which does the same) ends it as Ctrl-C ends a command later, with exit code 130 and no
traceback."""

from __future__ import annotations

import sys

from grasp_viewer.support.interrupts import INTERRUPTED


def main() -> None:
    """Start the CLI; Ctrl-C while its modules import exits 130, as it does later."""
    try:
        from grasp_viewer.cli import main as cli_main
    except KeyboardInterrupt:
        sys.exit(INTERRUPTED)
    cli_main()


if __name__ == "__main__":
    main()
