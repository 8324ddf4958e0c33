#!/usr/bin/env python3
"""Compares two `kinecal experiment --json` outputs number by number.

    python3 benches/reference/json_diff.py before.json after.json

Prints every non-numeric difference (names, strings, lengths), then how many
numbers differ, the largest absolute and relative difference and where.
Written for issue 11 ("the experiment's JSON before and after agrees"):
standard library only.
"""
import json
import sys


def main(a_path, b_path):
    a = json.load(open(a_path))
    b = json.load(open(b_path))
    diffs, count = [], [0]

    def walk(x, y, path):
        if isinstance(x, dict):
            for k in x:
                if k in y:
                    walk(x[k], y[k], f"{path}/{k}")
                else:
                    print("missing", f"{path}/{k}")
        elif isinstance(x, list):
            if len(x) != len(y):
                print("length", path, len(x), len(y))
                return
            for i, (u, v) in enumerate(zip(x, y)):
                walk(u, v, f"{path}[{i}]")
        elif isinstance(x, (int, float)) and not isinstance(x, bool):
            count[0] += 1
            if x != y:
                rel = abs(x - y) / max(abs(x), abs(y), 1e-300)
                diffs.append((abs(x - y), rel, path, x, y))
        elif x != y:
            print("differs", path, repr(x), repr(y))

    walk(a, b, "")
    print(f"{len(diffs)} of {count[0]} numbers differ")
    if diffs:
        ab = max(diffs)
        rel = max(diffs, key=lambda d: d[1])
        print(f"largest absolute difference {ab[0]:.3e} at {ab[2]} ({ab[3]!r} -> {ab[4]!r})")
        print(f"largest relative difference {rel[1]:.3e} at {rel[2]} ({rel[3]!r} -> {rel[4]!r})")


if __name__ == "__main__":
    main(*sys.argv[1:3])
