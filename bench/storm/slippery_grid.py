#!/usr/bin/env python3
"""Generate the N x N slippery grid of issue 17 as a PRISM MDP.

Four actions; each moves the intended way with probability 0.9 and slips to each
perpendicular neighbour with probability 0.05 (walls clamp). Four rows of holes
(y = k * N / 5, k = 1..4) each have one bridge cell; holes and the goal are absorbing.
Reach-avoid from (0, 0) to (N-1, N-1): label "hole" (avoid) and "goal". For N = 1000:
10^6 states, about 1.2e7 transitions.

Usage: slippery_grid.py N OUT.prism [--rows 4]
"""
import argparse

MOVES = {
    "up": ("(y'=min(y+1,N-1))", "(x'=max(x-1,0))", "(x'=min(x+1,N-1))"),
    "down": ("(y'=max(y-1,0))", "(x'=max(x-1,0))", "(x'=min(x+1,N-1))"),
    "left": ("(x'=max(x-1,0))", "(y'=max(y-1,0))", "(y'=min(y+1,N-1))"),
    "right": ("(x'=min(x+1,N-1))", "(y'=max(y-1,0))", "(y'=min(y+1,N-1))"),
}


def prism(n, rows):
    walls = []
    for k in range(1, rows + 1):
        y = k * n // (rows + 1)
        bridge = (n - 2) if k % 2 else 1  # alternate sides: the path zigzags
        walls.append(f"(y = {y} & x != {bridge})")
    out = ["mdp", "", f"const int N = {n};", ""]
    out.append(f"formula hole = {' | '.join(walls) if walls else 'false'};")
    out.append("formula at_goal = x = N - 1 & y = N - 1;")
    out.append("formula done = hole | at_goal;")
    out += ["", "module grid", "  x : [0..N-1] init 0;", "  y : [0..N-1] init 0;"]
    for a, (m, s1, s2) in MOVES.items():
        out.append(f"  [{a}] !done -> 0.9 : {m} + 0.05 : {s1} + 0.05 : {s2};")
    out.append("  [] done -> true;")
    out += ["endmodule", "", 'label "hole" = hole;', 'label "goal" = at_goal;', ""]
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int)
    ap.add_argument("out")
    ap.add_argument("--rows", type=int, default=4)
    a = ap.parse_args()
    with open(a.out, "w") as f:
        f.write(prism(a.n, a.rows))


if __name__ == "__main__":
    main()
