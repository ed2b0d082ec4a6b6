"""``python -m linkcal.cli``: the ``linkcal`` command line."""

import sys

try:
    from linkcal.cli import main
except KeyboardInterrupt:  # Ctrl-C while the libraries load: the same one line as during a command
    print("linkcal: interrupted (Ctrl-C)", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
