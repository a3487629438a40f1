"""Kinds of damage to a cache manifest (issue 17), shared by the format's tests
(tests/python/test_addon_cache_damage.py) and the CLI's (tests/blender/test_cli_safety.py). Each is a
function of (the good manifest's bytes, its dict) -> the damaged bytes, for the one-object entry
"Obj" (the Blender tests rename it). Standard library only."""
import json


def with_value(doc, path, value):
    """A deep copy of doc with doc[path[0]][path[1]]... set to value (or removed for DROP)."""
    out = json.loads(json.dumps(doc))
    d = out
    for k in path[:-1]:
        d = d[k]
    if value is DROP:
        del d[path[-1]]
    else:
        d[path[-1]] = value
    return out


DROP = object()

# Each kind of damage: a function of (the good manifest's text, its dict) -> the damaged bytes.
DAMAGE = {
    "empty file": lambda t, d: b"",
    "truncated": lambda t, d: t[: len(t) // 2],
    "one byte short": lambda t, d: t[:-2],
    "not UTF-8": lambda t, d: b"\xff\xfe" + t,
    "NUL bytes": lambda t, d: b"\0" * 64,
    "a JSON list": lambda t, d: b"[]",
    "a JSON string": lambda t, d: b'"frames"',
    "JSON null": lambda t, d: b"null",
    "a JSON number": lambda t, d: b"1",
    "deeply nested": lambda t, d: b"[" * 100000 + b"]" * 100000,
    "version missing": lambda t, d: json.dumps(with_value(d, ["version"], DROP)).encode(),
    "version a string": lambda t, d: json.dumps(with_value(d, ["version"], "1")).encode(),
    "version true": lambda t, d: json.dumps(with_value(d, ["version"], True)).encode(),
    "frame of another frame": lambda t, d: json.dumps(with_value(d, ["frame"], 4)).encode(),
    "objects missing": lambda t, d: json.dumps(with_value(d, ["objects"], DROP)).encode(),
    "objects a list": lambda t, d: json.dumps(with_value(d, ["objects"], ["Obj"])).encode(),
    "objects a string": lambda t, d: json.dumps(with_value(d, ["objects"], "Obj")).encode(),
    "objects a number": lambda t, d: json.dumps(with_value(d, ["objects"], 7)).encode(),
    "entry a list": lambda t, d: json.dumps(with_value(d, ["objects", "Obj"], [1, 2])).encode(),
    "entry null": lambda t, d: json.dumps(with_value(d, ["objects", "Obj"], None)).encode(),
    "file missing": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "file"], DROP)).encode(),
    "file a number": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "file"], 12)).encode(),
    "file a list": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "file"], ["a"])).encode(),
    "file empty": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "file"], "")).encode(),
    "file a folder": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "file"], "objects")).encode(),
    "hash missing": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "hash"], DROP)).encode(),
    "hash a number": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "hash"], 5)).encode(),
    "num_points missing": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "num_points"], DROP)).encode(),
    "num_points a string": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "num_points"], "20")).encode(),
    "num_points NaN": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "num_points"], float("nan"))).encode(),
    "num_points negative": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "num_points"], -20)).encode(),
    "num_points true": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "num_points"], True)).encode(),
    "channels a string": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "channels"], "3")).encode(),
    "channels wrong": lambda t, d: json.dumps(with_value(d, ["objects", "Obj", "channels"], 4)).encode(),
}


def damage(path, kind, name="Obj"):
    """Overwrites the manifest at path with DAMAGE[kind] of itself; name: its object's entry."""
    with open(path, "rb") as f:
        text = f.read()
    doc = json.loads(text)
    doc["objects"] = {("Obj" if k == name else k): v for k, v in doc["objects"].items()}
    out = DAMAGE[kind](json.dumps(doc).encode(), doc)
    if name != "Obj":
        out = out.replace(b'"Obj"', json.dumps(name).encode())
    with open(path, "wb") as f:
        f.write(out)
