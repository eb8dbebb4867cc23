"""Session 33: two closed-loop runs on the same episodes side by side, per level over scenes 1000-1002: successes,
episodes gained and lost, a two-sided sign test on those, and blocked moves (and their share of all moves).

    E=models/pignav-sim/eval; python $E/dagger/paired.py $E/pair/eval_pw $E/dagger/eval_dag1
(each argument a prefix: PREFIX_s1000.json, PREFIX_s1001.json, PREFIX_s1002.json; `--scenes 0` for other scenes,
as for the demo apartment's runs: paired.py --scenes 0 A/eval_v6 B/eval_ftv4 reads A/eval_v6_s0.json, ...)
Session 40: an argument may instead be a comma-separated list of `pignav-demo eval --json` files, pooled (e.g. two
episode seeds: paired.py A_s0.json,A_s0_seed1.json B_s0.json,B_s0_seed1.json); the two lists pair file by file.
"""

import argparse
import json
import math
import sys


def sign_test(gained: int, lost: int) -> float:
    n = gained + lost
    if n == 0:
        return 1.0
    k = min(gained, lost)
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2**n)


def load(prefix: str, scenes: list[int]) -> dict:
    files = prefix.split(",") if prefix.endswith(".json") else [f"{prefix}_s{s}.json" for s in scenes]
    eps = {}
    for i, f in enumerate(files):
        for e in json.load(open(f))["episodes"]:
            eps[(i, e["scene"], e["level"], e["index"])] = e
    return eps


def main() -> None:
    ap = argparse.ArgumentParser(description="two closed-loop runs on the same episodes, side by side")
    ap.add_argument("a", help="prefix of run A's files (PREFIX_sSCENE.json)")
    ap.add_argument("b", help="prefix of run B's files")
    ap.add_argument("--scenes", type=lambda v: [int(x) for x in v.split(",")], default=[1000, 1001, 1002],
                    help="comma-separated scene seeds (default 1000,1001,1002)")
    args = ap.parse_args()
    try:
        a, b = load(args.a, args.scenes), load(args.b, args.scenes)
    except FileNotFoundError as e:
        sys.exit(f"paired.py: {e.filename} not found (give each run's prefix, without _sSCENE.json)")
    if a.keys() != b.keys() or any(a[k]["start"] != b[k]["start"] or a[k]["goal"] != b[k]["goal"] for k in a):
        sys.exit("the two runs are not the same episodes")
    print("| level | episodes | successes A -> B | gained / lost | sign test p | blocked moves A -> B |")
    print("|---|---|---|---|---|---|")
    for level in ("easy", "medium", "hard", "all"):
        keys = [k for k in a if level in (k[2], "all")]
        sa, sb = (sum(r[k]["success"] for k in keys) for r in (a, b))
        gained = sum(b[k]["success"] and not a[k]["success"] for k in keys)
        lost = sum(a[k]["success"] and not b[k]["success"] for k in keys)
        ca, cb = (sum(r[k]["collisions"] for k in keys) for r in (a, b))
        print(f"| {level} | {len(keys)} | {sa} -> {sb} | {gained} / {lost} | {sign_test(gained, lost):.3f} | "
              f"{ca} -> {cb} |")
    share = [sum(r[k]["collisions"] for k in r) / sum(r[k]["steps"] for k in r) for r in (a, b)]
    print(f"\nshare of all moves blocked: A {share[0]:.3f}, B {share[1]:.3f}")


if __name__ == "__main__":
    main()
