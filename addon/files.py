"""Files written whole or not at all, for the cache (cache.py) and the farm's records (farm.py).
Standard library only: farm.py imports it from the add-on folder without Blender or numpy."""

import os
import tempfile


def atomic_write(path, write):
    """Calls write(file) on a temporary file beside path (binary, named .tmp-*.part), fsyncs it and
    renames it onto path: a reader sees the old file or the new one, and a killed writer leaves only
    a .tmp- file that cleaning removes. The temporary file is removed if write fails."""
    folder = os.path.dirname(path)
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".part", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
