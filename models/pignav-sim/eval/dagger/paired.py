"""Session 33: two closed-loop runs on the same episodes side by side, per level over scenes 1000-1002: successes,
episodes gained and lost, a two-sided sign test on those, and blocked moves (and their share of all moves).

    E=models/pignav-sim/eval; python $E/dagger/paired.py $E/pair/eval_pw $E/dagger/eval_dag1
(each argument a prefix: PREFIX_s1000.json, PREFIX_s1001.json, PREFIX_s1002.json)
"""

import json
import math
import sys


def sign_test(gained: int, lost: int) -> float:
    n = gained + lost
    if n == 0:
        return 1.0
    k = min(gained, lost)
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2**n)


def load(prefix: str) -> dict:
    eps = {}
    for s in (1000, 1001, 1002):
        for e in json.load(open(f"{prefix}_s{s}.json"))["episodes"]:
            eps[(s, e["level"], e["index"])] = e
    return eps


def main() -> None:
    a, b = load(sys.argv[1]), load(sys.argv[2])
    if a.keys() != b.keys() or any(a[k]["start"] != b[k]["start"] or a[k]["goal"] != b[k]["goal"] for k in a):
        sys.exit("the two runs are not the same episodes")
    print("| level | episodes | successes A -> B | gained / lost | sign test p | blocked moves A -> B |")
    print("|---|---|---|---|---|---|")
    for level in ("easy", "medium", "hard"):
        keys = [k for k in a if k[1] == level]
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
