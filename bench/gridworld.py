#!/usr/bin/env python3
"""Generate an N x N slippery gridworld with holes and bridges, as PRISM and as a safespec spec.

The agent starts at (0, 0) and must reach (N-1, N-1). Every move goes the intended way with
probability 1 - slip and slips to each perpendicular neighbour with probability slip / 2
(walls clamp). Every 8th row (y mod 8 == 4) is a wall of holes crossed only by one-cell bridges
every 16 columns (shifted per wall); a sparse pattern of extra holes is scattered elsewhere.
Holes and the goal are absorbing. Labels: "hole" (unsafe) and "goal".

Usage: gridworld.py N OUT_PREFIX [--slip 0.1]   -> OUT_PREFIX.prism and OUT_PREFIX.safe
"""
import argparse

HOLE = (
    "((mod(y, 8) = 4 & mod(x + 3 * floor(y / 8), 16) != 0) | (mod(y, 8) != 4 & mod(7 * x + 13 * y, 29) = 0))"
    " & !(x = 0 & y = 0) & !(x = N - 1 & y = N - 1)"
)
MOVES = {
    # action: (intended, slip a, slip b) as (x', y') expressions
    "up": ("(y'=min(y+1,N-1))", "(x'=max(x-1,0))", "(x'=min(x+1,N-1))"),
    "down": ("(y'=max(y-1,0))", "(x'=max(x-1,0))", "(x'=min(x+1,N-1))"),
    "left": ("(x'=max(x-1,0))", "(y'=max(y-1,0))", "(y'=min(y+1,N-1))"),
    "right": ("(x'=min(x+1,N-1))", "(y'=max(y-1,0))", "(y'=min(y+1,N-1))"),
}


def prism(n, slip):
    out = ["mdp", "", f"const int N = {n};", f"const double slip = {slip};", ""]
    out.append(f"formula hole = {HOLE};")
    out.append("formula at_goal = x = N - 1 & y = N - 1;")
    out.append("formula done = hole | at_goal;")
    out += ["", "module grid", "  x : [0..N-1] init 0;", "  y : [0..N-1] init 0;"]
    for a, (m, s1, s2) in MOVES.items():
        out.append(f"  [{a}] !done -> 1 - slip : {m} + slip / 2 : {s1} + slip / 2 : {s2};")
    out.append("  [] done -> true;")
    out += ["endmodule", "", 'label "hole" = hole;', 'label "goal" = at_goal;', ""]
    return "\n".join(out)


def safe(n, slip):
    hole = HOLE.replace(" = ", " == ")
    out = [f"spec gridworld_{n}", "", f"const N = {n}", f"const slip = {slip}", "delta 0.001", ""]
    out += ["state x: int in [0, N - 1] init 0", "state y: int in [0, N - 1] init 0", "action up, down, left, right", ""]
    out.append(f"formula hole = {hole}")
    out.append("formula at_goal = x == N - 1 & y == N - 1")
    out.append("formula done = hole | at_goal")
    out += ["", "transitions {"]
    for a, (m, s1, s2) in MOVES.items():
        out.append(f"  [{a}] !done -> 1 - slip: {m} + slip / 2: {s1} + slip / 2: {s2}")
    out.append("  [] done -> true")
    out += ["}", "", "unsafe fell: hole", "goal reached: at_goal", "", "verify {"]
    out.append("  reach_safely: Pmax(!unsafe U goal) >= 0.5")
    out += ["}", ""]
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int)
    ap.add_argument("out_prefix")
    ap.add_argument("--slip", type=float, default=0.1)
    a = ap.parse_args()
    if a.n < 2:
        raise SystemExit("N must be at least 2")
    with open(a.out_prefix + ".prism", "w") as f:
        f.write(prism(a.n, a.slip))
    with open(a.out_prefix + ".safe", "w") as f:
        f.write(safe(a.n, a.slip))


if __name__ == "__main__":
    main()
