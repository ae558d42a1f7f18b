"""The ``mimopi`` console script: interrupts are handled before the library (numpy, scipy, ...) is imported.

Importing takes about a second; a Ctrl-C or SIGTERM in that second must end the command like one
later on (one line, exit 128 + the signal's number), not with a traceback from inside an import.
"""

import signal
import sys


def _quit_during_import(signum, frame):
    sys.stderr.write("mimopi: interrupted\n")
    sys.stderr.flush()
    raise SystemExit(128 + signum)


def main():
    previous = {s: signal.signal(s, _quit_during_import) for s in (signal.SIGINT, signal.SIGTERM)}
    from mimopi.cli import main as cli_main

    for s, handler in previous.items():
        signal.signal(s, handler)
    return cli_main()


if __name__ == "__main__":
    sys.exit(main())
