"""python -m wheelgait serve [server options]: runs wheelgait-server in the foreground.

The binary is found as for the embedded server ($WHEELGAIT_SERVER, PATH, the build tree the
package was installed from); every option is passed on (`python -m wheelgait serve --help`
lists them), e.g. `python -m wheelgait serve --bind tcp://127.0.0.1:5555 --threads 4`.
"""
import os
import sys

from .embedded import find_server
from .errors import ServerUnavailable

USAGE = "usage: python -m wheelgait serve [wheelgait-server options, e.g. --bind ENDPOINT]"


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE)
        return 0
    if argv[0] != "serve":
        print("unknown command %r\n%s" % (argv[0], USAGE), file=sys.stderr)
        return 2
    try:
        binary = find_server()
    except ServerUnavailable as error:
        print("wheelgait: %s" % error, file=sys.stderr)
        return 1
    print("wheelgait: running %s %s" % (binary, " ".join(argv[1:])), file=sys.stderr, flush=True)
    os.execv(binary, [binary] + argv[1:])


if __name__ == "__main__":
    sys.exit(main())
