#!/usr/bin/env python3
"""The paper's simulation exponents beside Fringe's, from an avalanche stats.json.

Usage: samples/dem/paper_table.py RUN/avalanches/stats.json
Prints a Markdown table: per data set and quantity, the paper's exponent (its Table of local
exponents, simulation 2, and the global beta of its simulations) and Fringe's MLE exponent with its
standard error, the fit range (x_min and the tail size), the KS goodness-of-fit p and the flags.
"""
import json
import sys

# (data set, quantity, the paper's value, its uncertainty or None)
PAPER = [
    ("global", "size", 1.43, 0.14),
    ("local_displacement", "n_grains", 1.82, 0.10),
    ("local_rotation", "n_grains", 2.32, 0.17),
    ("local_energy_drop", "n_grains", 2.70, 0.13),
    ("local_displacement", "size", 1.63, None),
    ("local_rotation", "size", 1.62, None),
    ("local_energy_drop", "size", 2.08, 0.1),
]


def fmt(v, spec=".3g"):
    return "–" if v is None else format(v, spec)


def main():
    stats = json.load(open(sys.argv[1]))
    print("| data set | measured by | paper | Fringe | x_min | tail / all | gof p | flags |")
    print("|---|---|---|---|---|---|---|---|")
    for name, quantity, value, err in PAPER:
        q = stats.get(name, {}).get(quantity, {})
        paper = f"{value:.2f}" + (f" ± {err:.2f}" if err else "")
        ours = "–"
        if q.get("exponent") is not None:
            ours = f"{q['exponent']:.2f} ± {q['exponent_se']:.2f}"
        what = "number of grains" if quantity == "n_grains" else "total change"
        if name == "global":
            what = "energy released"
        tail = f"{q.get('n_tail') or 0} / {q.get('n', 0)}"
        print(f"| {name} | {what} | {paper} | {ours} | {fmt(q.get('xmin'))} | {tail} | "
              f"{fmt(q.get('gof_p'), '.2f')} | {', '.join(q.get('flags', [])) or '–'} |")


if __name__ == "__main__":
    main()
