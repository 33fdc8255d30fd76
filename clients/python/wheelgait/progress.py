"""Progress bars for long loops: tqdm's when python3-tqdm is installed and stderr is a terminal,
else the iterable as it is (logs and tests stay clean)."""
import sys


def progress(iterable, total=None, desc=None, force=None):
    """tqdm(iterable) on a terminal, `iterable` otherwise. force: True/False overrides the
    terminal check (tqdm must still be importable)."""
    show = sys.stderr.isatty() if force is None else force
    if not show:
        return iterable
    try:
        from tqdm import tqdm
    except ImportError:
        return iterable
    return tqdm(iterable, total=total, desc=desc, leave=False, dynamic_ncols=True)


def write(line):
    """print(line), above a running bar when tqdm is there."""
    try:
        from tqdm import tqdm

        tqdm.write(line)
    except ImportError:
        print(line, flush=True)
