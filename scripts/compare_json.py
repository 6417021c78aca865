"""Largest relative difference between the numbers of two ``experiment --json`` files.

Usage: python scripts/compare_json.py BEFORE.json AFTER.json
"""

import json
import math
import sys


def numbers(doc, path=""):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from numbers(v, f"{path}.{k}")
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from numbers(v, f"{path}[{i}]")
    elif isinstance(doc, (int, float)) and not isinstance(doc, bool):
        yield path, float(doc)


def main() -> int:
    a, b = (dict(numbers(json.load(open(p)))) for p in sys.argv[1:3])
    if a.keys() != b.keys():
        print("different keys:", sorted(a.keys() ^ b.keys())[:10])
    worst, where = 0.0, None
    for key in a.keys() & b.keys():
        x, y = a[key], b[key]
        if math.isnan(x) and math.isnan(y):
            continue
        d = abs(x - y) / max(abs(x), abs(y)) if x != y else 0.0
        if d > worst:
            worst, where = d, key
    print(f"{len(a)} numbers; largest relative difference {worst:.3g}" + (f" at {where}" if where else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
