"""The machine's memory as the engine's budget counts it, for the add-on's own allocations (the
medium lattice, media.py) and the budget preference (preferences.py). No bpy.

The engine's reading (native/src/resources.cpp, available_memory) is not exported to Python, so
this reads the same sources the same way: MemAvailable of /proc/meminfo, lowered to what the
cgroup v2 memory.max at /sys/fs/cgroup leaves (containers, systemd scopes)."""

CGROUP = "/sys/fs/cgroup"


class BudgetError(MemoryError):
    """A request over the memory budget, refused before anything was allocated."""


def _meminfo(key):
    """One 'key: N kB' line of /proc/meminfo in bytes, or None."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                name, _, rest = line.partition(":")
                if name == key:
                    return int(rest.split()[0]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup(name):
    """A number in the cgroup file name ('max' or unreadable: None)."""
    try:
        with open(f"{CGROUP}/{name}") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _lowest(*values):
    known = [v for v in values if v is not None]
    return min(known) if known else None


def available_bytes():
    """Bytes this process may still allocate, or None where nothing can be read."""
    limit, used = _cgroup("memory.max"), _cgroup("memory.current")
    room = max(limit - used, 0) if limit is not None and used is not None else None
    return _lowest(_meminfo("MemAvailable"), room)


def total_bytes():
    """The machine's memory (MemTotal, lowered to the cgroup's memory.max), or None."""
    return _lowest(_meminfo("MemTotal"), _cgroup("memory.max"))


def effective_budget(requested):
    """min(requested bytes, available_bytes()): what a request is checked against."""
    avail = available_bytes()
    return int(requested) if avail is None else min(int(requested), avail)


def check(nbytes, budget, what):
    """Raises BudgetError naming what when nbytes is over effective_budget(budget)."""
    limit = effective_budget(budget)
    if nbytes <= limit:
        return
    over = "the memory budget" if limit == budget else "this machine's available memory"
    raise BudgetError(f"{what} needs about {nbytes / 2**30:.2f} GiB, over {over} of {limit / 2**30:.2f} GiB; "
                      f"nothing was built (lower the resolution, or raise the budget in the add-on preferences)")
