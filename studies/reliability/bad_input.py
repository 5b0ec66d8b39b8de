"""Bad input, exhaustively: every key of the scene schema with every bad value of its kind
(tests/test_reliability.py::_bad_values), an unknown key in every table, and the consistency cases;
each must be refused with status 2, one line naming the key, no traceback, and nothing in the output
folder but error.txt. Prints a table by key kind (docs/reliability.md) and writes OUT/bad_input.json.

    python studies/reliability/bad_input.py
"""
import collections
import json
import os
import shutil
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests")]

import test_reliability as T  # noqa: E402


def attempt(data, key):
    tmp = tempfile.mkdtemp()
    try:
        T._refused_cleanly(data, key, tmp)
        return None
    except AssertionError as exc:
        return str(exc)[:300]
    finally:
        shutil.rmtree(tmp)


def main():
    table = collections.defaultdict(lambda: [0, 0, 0])      # kind: keys, tried, refused cleanly
    failures = []
    for printed, where, spec in T.KEYS:
        table[spec.kind][0] += 1
        for value in T._bad_values(spec):
            data = T._base_scene()
            T._apply(data, where, value)
            table[spec.kind][1] += 1
            why = attempt(data, printed)
            if why is None:
                table[spec.kind][2] += 1
            else:
                failures.append((printed, repr(value), why))
    for name in T.TABLES:
        data = T._base_scene()
        (data if not name else data.setdefault(name, {}))["no_such_key"] = 1.0
        table["unknown key"][0] += 1
        table["unknown key"][1] += 1
        why = attempt(data, f"{name}.no_such_key" if name else "no_such_key")
        table["unknown key"][2] += why is None
        if why:
            failures.append((name, "no_such_key", why))
    for name, tables, key, text in T.CONSISTENCY:
        data = dict(T.small_scene(), **tables)
        table["consistency"][0] += 1
        table["consistency"][1] += 1
        why = attempt(data, key)
        table["consistency"][2] += why is None
        if why:
            failures.append((name, key, why))
    print("| key kind | keys | bad values tried | refused cleanly |")
    print("|---|---:|---:|---:|")
    for kind, (keys, tried, ok) in sorted(table.items()):
        print(f"| {kind} | {keys} | {tried} | {ok} |")
    total = [sum(v[i] for v in table.values()) for i in range(3)]
    print(f"| **all** | {total[0]} | {total[1]} | {total[2]} |")
    for f in failures:
        print("FAILED", *f)
    out = os.path.join(ROOT, "studies", "reliability", "out")
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "bad_input.json"), "w") as fh:
        json.dump({"by_kind": dict(table), "total": total, "failures": failures}, fh, indent=1)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
