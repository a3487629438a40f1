"""Frame ranges and their chunks, shared by the command line (sequence.py, batch.py) and the farm
(farm.py): the one definition of which frames `--frames A-B,C` and `--chunk K/N` mean. Plain Python:
farm.py imports it from the add-on folder without Blender."""


class FrameRangeError(ValueError):
    """A frame range or chunk that does not parse; the message says how to write it."""


def parse_frames(text):
    """'1-24', '5', '1-10,20-24' -> sorted unique frames (negative frames allowed: '-5--1')."""
    frames = set()
    for part in str(text).split(","):
        part = part.strip()
        try:
            if "-" in part[1:]:
                i = part.index("-", 1)
                a, b = int(part[:i]), int(part[i + 1:])
                if b < a:
                    raise ValueError
                frames.update(range(a, b + 1))
            else:
                frames.add(int(part))
        except ValueError:
            raise FrameRangeError(f"bad frame range '{part}' (use A-B, A or A-B,C-D)") from None
    if not frames or len(frames) > 1_000_000:
        raise FrameRangeError(f"bad frame range '{text}'")
    return sorted(frames)


def part(frames, k, n):
    """Part k (1-based) of the n contiguous, near-equal parts of frames: frames[(k-1)m/n : km/n]."""
    m = len(frames)
    return frames[(k - 1) * m // n:k * m // n]


def parse_chunk(chunk):
    """'K/N' -> (K, N) with 1 <= K <= N."""
    try:
        k, n = (int(x) for x in str(chunk).split("/"))
    except ValueError:
        raise FrameRangeError(f"bad chunk '{chunk}' (use K/N, 1 <= K <= N)") from None
    if not 1 <= k <= n:
        raise FrameRangeError(f"bad chunk '{chunk}' (use K/N, 1 <= K <= N)")
    return k, n
