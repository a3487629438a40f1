"""Files written whole or not at all, for the cache (cache.py) and the farm's records (farm.py), and
the removal of the temporary files that a killed writer leaves. Standard library only: farm.py
imports it from the add-on folder without Blender or numpy."""

import os
import re
import socket
import stat
import tempfile
import time

# A temporary file older than this belongs to no live write: one frame's file is written in seconds.
STALE_AGE_S = 3600.0

_TEMP = re.compile(r"\.tmp-(?:([A-Za-z0-9]{1,32})\.(\d{1,10})-)?[A-Za-z0-9_]+\.part")


def host_tag():
    """This machine's name as it goes into a temporary file's name (letters and digits only)."""
    return re.sub(r"[^A-Za-z0-9]", "", socket.gethostname())[:32] or "host"


def temporary_owner(name):
    """(host tag, pid) of the writer of a temporary file named name, (None, None) for one of ours
    without an owner (an older name), or None when name is not one of our temporary files."""
    m = _TEMP.fullmatch(name)
    if m is None:
        return None
    return (m.group(1), int(m.group(2))) if m.group(1) else (None, None)


def atomic_write(path, write):
    """Calls write(file) on a temporary file beside path (binary, named .tmp-<host>.<pid>-*.part),
    fsyncs it and renames it onto path: a reader sees the old file or the new one, and a killed
    writer leaves only a .tmp- file that remove_stale_temporaries removes. The temporary file is
    removed if write fails."""
    folder = os.path.dirname(path)
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".tmp-{host_tag()}.{os.getpid()}-", suffix=".part", dir=folder)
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


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: a process of another user has the pid
        return True
    return True


def _stale(st, owner, now, max_age_s):
    host, pid = owner
    if now - st.st_mtime > max_age_s:
        return True
    # A writer on this machine whose process has ended left it; one on another machine (a farm's
    # shared folder) is judged by age alone, since its process cannot be asked.
    return host == host_tag() and pid is not None and pid != os.getpid() and not _alive(pid)


def remove_stale_temporaries(folders, max_age_s=STALE_AGE_S):
    """Removes the temporary files of writes that were killed before their rename, in folders (not
    below them): only regular files named as atomic_write names them, owned by this user, whose
    writer is a process of this machine that has ended or which are older than max_age_s. A live
    writer's file, a link, or anything else is left alone. Returns the removed paths."""
    removed, now, uid = [], time.time(), os.getuid()
    for folder in folders:
        try:
            names = os.listdir(folder)
        except OSError:
            continue
        for name in names:
            owner = temporary_owner(name)
            if owner is None:
                continue
            path = os.path.join(folder, name)
            try:
                st = os.lstat(path)
                if stat.S_ISREG(st.st_mode) and st.st_uid == uid and _stale(st, owner, now, max_age_s):
                    os.unlink(path)
                    removed.append(path)
            except OSError:
                continue
    return removed
