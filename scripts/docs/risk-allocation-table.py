#!/usr/bin/env python3
"""The risk-allocation table of docs/risk-allocation.md from two `sim sweep` outputs.

Usage: risk-allocation-table.py SWEEP/sweep.json            (one sweep with both measures)
       risk-allocation-table.py PROBABILITY/sweep.json UNION_BOUND/sweep.json

Per world and Δc: the probability-held cell's episodes, observed collision rate with its
95 % Wilson interval, the predicted rate, observed / predicted (with the interval's ends
over the prediction) and observed / Δc; then both cells' mean ET and the ET saved.
"""
import json
import sys


def cells(path, measure=None):
    return {
        (r["world"], r["risk"]): r
        for r in json.load(open(path))
        if measure is None or r.get("risk_measure") == measure
    }


def pct(x):
    return f"{100 * x:.2f}"


def main():
    if len(sys.argv) == 2:
        prob, bound = cells(sys.argv[1], "probability"), cells(sys.argv[1], "union-bound")
    else:
        prob, bound = cells(sys.argv[1]), cells(sys.argv[2])
    print("| world | Δc | episodes | observed % [95 % CI] | predicted % | obs / pred [95 % CI] | obs / Δc | ET probability [s] | ET union bound [s] (episodes) | ET saved [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (world, risk), r in prob.items():
        c = r["collision_rate"]
        if not c["trials"]:
            continue  # a cell an interrupted sweep did not reach
        pred = r["predicted_rate"]
        if pred and pred > 0:
            ratio = f"{c['rate'] / pred:.2f} [{c['lower'] / pred:.2f}, {c['upper'] / pred:.2f}]"
        else:
            ratio = "-"
        b = bound.get((world, risk))
        et = r["execution_time"]["mean"]
        et_b = b["execution_time"]["mean"] if b and b["collision_rate"]["trials"] else float("nan")
        print(
            f"| {world} | {risk} | {c['trials']} | {pct(c['rate'])} [{pct(c['lower'])}, {pct(c['upper'])}] | {pct(pred)} | {ratio} "
            f"| {c['rate'] / risk:.2f} | {et:.1f} | {et_b:.1f} ({b['runs'] if b else 0}) | {et_b - et:.1f} |"
        )


if __name__ == "__main__":
    main()
