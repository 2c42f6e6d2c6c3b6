#!/usr/bin/env python3
"""Constrained-optimal policies against Storm's multi-objective model checking, in one run.

For each model and bound b: safespec runs
`safespec pareto SPEC --objectives GOAL,UNSAFE --bound b --format json` (the occupancy LP, its
policy re-checked on the induced chain, exactly when the policy attains the bound), and Storm
(stormpy) checks `multi(Pmax=? [ !"UNSAFE" U ("GOAL" & !"UNSAFE") ], P<=b [ F "UNSAFE" ])`: a state
that is both goal and unsafe counts as unsafe, as in safespec's LP (consensus.2 has such states;
with plain `U "GOAL"` Storm counts them as reached and reports 1.0 where both tools agree on
5/9 here).

Models:
- shortcut: a hand-made MDP with the exact front 0.5 + 4b (b <= 0.1); at b = 0.1 the optimum
  is a deterministic policy whose unsafe probability is exactly b;
- specs/warehouse.safe and specs/courier.safe: safespec reads the spec, Storm a PRISM text of
  the same model (below; the bench prints both tools' state counts, which must match);
- the bench's slippery gridworld N = 10 (bench/gridworld.py);
- QVBS models of ../shared/benchmarks (read by `safespec import`): consensus.2, csma.2-2,
  csma.2-4, wlan.0 and pacman, some with a label added at the end of a copy of the file (the
  trade-offs named in the table). Goal states of every model are absorbing or can reach no
  unsafe state, so "unsafe before goal" (safespec's LP) and "F unsafe" (Storm) agree. Bounds
  of 0 are left out: Storm's multi-objective check did not finish P<=0 on the warehouse or
  the courier in 120 s (wlan.0: 98 s).

Agreement: Storm's multi-objective default precision is 1e-4, absolute
(`--multiobjective:precision`, default 1e-04, type `abs`, in Storm's
settings/modules/MultiObjectiveSettings.cpp). A row agrees when |safespec - Storm| <= 1e-4 plus
the width of safespec's own re-checked interval, or when both say infeasible. The bench exits 1
if a row disagrees. Each tool run has a time limit (STORM_TIMEOUT, default 300 s; Storm runs in
a child process so it can be stopped).

Usage: bench/storm/multi.py            (run by bench/storm/run.sh, or directly with a Python
that has stormpy; SAFESPEC_BIN picks the binary, default target/release/safespec)
"""
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
BIN = os.environ.get("SAFESPEC_BIN", os.path.join(ROOT, "target", "release", "safespec"))
QVBS = os.path.join(ROOT, "..", "shared", "benchmarks", "qvbs")
TIMEOUT = float(os.environ.get("STORM_TIMEOUT", "300"))
PRECISION = 1e-4

SHORTCUT = """mdp
// A shortcut that risks a crash, a slow route that may get stuck, and waiting forever.
module m
  s : [0..3] init 0;
  [risky] s=0 -> 0.9:(s'=1) + 0.1:(s'=2);
  [slow]  s=0 -> 0.5:(s'=1) + 0.5:(s'=3);
  [wait]  s=0 -> (s'=0);
  [done]  s>0 -> (s'=s);
endmodule
label "goal" = s=1;
label "crash" = s=2;
"""

# specs/warehouse.safe as PRISM (same variables, guards and updates; `1 - slip` and `slip / 2`
# as written there).
WAREHOUSE = """mdp
const int N = 5;
const double slip = 0.1;
const int B = 14;
formula collided = x = 2 & y >= 1 & y <= 3;
formula docked = x = 4 & y = 4;
formula done = collided | docked | battery = 0;
formula go = !done & battery > 0;
module robot
  x : [0..N-1] init 0;
  y : [0..N-1] init 0;
  battery : [0..B] init B;
  [north] go -> 1 - slip : (y' = min(y + 1, N - 1)) & (battery' = battery - 1)
    + slip / 2 : (x' = max(x - 1, 0)) & (battery' = battery - 1)
    + slip / 2 : (x' = min(x + 1, N - 1)) & (battery' = battery - 1);
  [south] go -> 1 - slip : (y' = max(y - 1, 0)) & (battery' = battery - 1)
    + slip / 2 : (x' = max(x - 1, 0)) & (battery' = battery - 1)
    + slip / 2 : (x' = min(x + 1, N - 1)) & (battery' = battery - 1);
  [east] go -> 1 - slip : (x' = min(x + 1, N - 1)) & (battery' = battery - 1)
    + slip / 2 : (y' = max(y - 1, 0)) & (battery' = battery - 1)
    + slip / 2 : (y' = min(y + 1, N - 1)) & (battery' = battery - 1);
  [west] go -> 1 - slip : (x' = max(x - 1, 0)) & (battery' = battery - 1)
    + slip / 2 : (y' = max(y - 1, 0)) & (battery' = battery - 1)
    + slip / 2 : (y' = min(y + 1, N - 1)) & (battery' = battery - 1);
  [] done -> true;
endmodule
label "unsafe" = collided;
label "goal" = docked;
"""

# specs/courier.safe as PRISM.
COURIER = """mdp
module courier
  s : [0..4] init 0;
  [dash] s = 0 -> 0.7 : (s' = 2) + 0.3 : (s' = 3);
  [walk] s = 0 -> (s' = 1);
  [dash] s = 1 -> 0.5 : (s' = 2) + 0.5 : (s' = 3);
  [walk] s = 1 -> 0.4 : (s' = 2) + 0.6 : (s' = 4);
  [] s >= 2 -> true;
endmodule
label "unsafe" = s = 3;
label "goal" = s = 2;
"""


def with_labels(src, labels, tmp, name):
    """A copy of PRISM file `src` with `labels` (lines) appended."""
    path = os.path.join(tmp, name)
    with open(src) as f, open(path, "w") as out:
        out.write(f.read())
        out.write("\n// added by bench/storm/multi.py\n" + "\n".join(labels) + "\n")
    return path


def safespec_value(model, bound, tmp):
    """(reach Quantity dict | None, seconds, states, note)."""
    if model["spec"]:
        spec = model["spec"]
    else:
        spec = os.path.join(tmp, "model.safe")
        args = [BIN, "import", model["prism"], "--unsafe", model["unsafe"], "--goal", model["goal"]]
        if model["consts"]:
            args += ["--const", model["consts"]]
        with open(spec, "w") as f:
            subprocess.run(args, stdout=f, stderr=subprocess.DEVNULL, check=True)
    t = time.time()
    try:
        out = subprocess.run([BIN, "pareto", spec, "--bound", str(bound), "--format", "json"], capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        return None, time.time() - t, None, f"timeout {TIMEOUT:.0f} s"
    dt = time.time() - t
    if out.returncode not in (0, 1):
        return None, dt, None, (out.stderr.strip().splitlines() or ["error"])[0]
    d = json.loads(out.stdout)
    if not d.get("feasible"):
        return None, dt, d.get("states"), "infeasible"
    rc = d["chosen"]["recheck"]
    return rc["reach"], dt, d.get("states"), "exact" if rc.get("exact") else ""


STORM_CHILD = r"""
import json, sys, time
import stormpy
prism, consts, goal, unsafe, bound = sys.argv[1:6]
t = time.time()
prog = stormpy.parse_prism_program(prism)
if consts:
    em = prog.expression_manager
    defs = {}
    for kv in consts.split(","):
        k, v = kv.split("=")
        var = prog.get_constant(k).expression_variable
        defs[var] = em.rational(stormpy.Rational(v)) if "." in v else em.integer(int(v))
    prog = prog.define_undefined_constants(defs).substitute_constants()
f = f'multi(Pmax=? [ !"{unsafe}" U ("{goal}" & !"{unsafe}") ], P<={bound} [ F "{unsafe}" ])'
props = stormpy.parse_properties(f, prog)
model = stormpy.build_model(prog, props)
r = stormpy.model_checking(model, props[0])
text = str(r).strip()
if text in ("{false}", "false"):
    v = "infeasible"
else:
    v = r.get_values()[model.initial_states[0]] if hasattr(r, "get_values") else float(text)
print(json.dumps({"value": v, "seconds": time.time() - t, "states": model.nr_states}))
"""


def storm_value(model, bound):
    """(value | 'infeasible' | None, seconds, states, note), Storm in a child process."""
    t = time.time()
    try:
        out = subprocess.run(
            [sys.executable, "-c", STORM_CHILD, model["prism"], model["consts"], model["goal"], model["unsafe"], str(bound)],
            capture_output=True, text=True, timeout=TIMEOUT,
        )
    except subprocess.TimeoutExpired:
        return None, time.time() - t, None, f"timeout {TIMEOUT:.0f} s"
    if out.returncode != 0:
        return None, time.time() - t, None, "storm: " + ((out.stderr.strip().splitlines() or ["error"])[-1])
    d = json.loads(out.stdout.strip().splitlines()[-1])
    return d["value"], d["seconds"], d["states"], ""


def models(tmp):
    def prism(name, path, consts, goal, unsafe, bounds, spec=None):
        return {"name": name, "prism": path, "consts": consts, "goal": goal, "unsafe": unsafe, "bounds": bounds, "spec": spec}

    def text(name, body):
        path = os.path.join(tmp, name)
        with open(path, "w") as f:
            f.write(body)
        return path

    out = [prism("shortcut (exact 0.5 + 4b)", text("shortcut.prism", SHORTCUT), "", "goal", "crash", [0.01, 0.05, 0.1])]
    specs = os.path.join(ROOT, "specs")
    out.append(prism("warehouse (specs/)", text("warehouse.prism", WAREHOUSE), "", "goal", "unsafe", [0.001, 0.01, 0.05, 0.1],
                     spec=os.path.join(specs, "warehouse.safe")))
    out.append(prism("courier (specs/)", text("courier.prism", COURIER), "", "goal", "unsafe", [0.01, 0.05, 0.2, 0.3],
                     spec=os.path.join(specs, "courier.safe")))
    grid = os.path.join(tmp, "grid10")
    subprocess.run([sys.executable, os.path.join(ROOT, "bench", "gridworld.py"), "10", grid], check=True, stdout=subprocess.DEVNULL)
    out.append(prism("gridworld N=10", grid + ".prism", "", "goal", "hole", [0.001, 0.05]))
    out.append(prism("consensus.2 K=2 (finished vs all 1)", os.path.join(QVBS, "consensus", "consensus.2.prism"), "K=2",
                     "finished", "all_coins_equal_1", [0.3, 0.45, 0.5]))
    out.append(prism("csma.2-2 (delivered vs max backoff)", os.path.join(QVBS, "csma", "csma.2-2.prism"), "",
                     "all_delivered", "collision_max_backoff", [0.1, 0.125, 0.2]))
    out.append(prism("csma.2-4 (delivered vs max backoff)", os.path.join(QVBS, "csma", "csma.2-4.prism"), "",
                     "all_delivered", "collision_max_backoff", [0.0005, 0.001, 0.01]))
    wlan = with_labels(os.path.join(QVBS, "wlan", "wlan.0.prism"),
                       ['label "sent" = s1=12 & s2=12;', 'label "collided" = col=COL;'], tmp, "wlan.0.prism")
    out.append(prism("wlan.0 COL=2 (sent vs 2 collisions)", wlan, "COL=2", "sent", "collided", [0.01, 0.1]))
    pac = with_labels(os.path.join(QVBS, "pacman", "pacman.nm"),
                      ['label "survived" = steps=MAXSTEPS & !((xP = xG0 & yP = yG0) | (xP = xG1 & yP = yG1));'], tmp, "pacman.nm")
    out.append(prism("pacman MAXSTEPS=5 (survive vs crash)", pac, "MAXSTEPS=5", "survived", "Crash", [0.5, 0.56, 0.8]))
    only = os.environ.get("MULTI_ONLY")
    return [m for m in out if not only or any(o in m["name"] for o in only.split(","))]


def main():
    tmp = tempfile.mkdtemp()
    print(f"safespec: {BIN}; agreement: |safespec - Storm| <= {PRECISION} (Storm's default multi-objective precision, absolute)"
          " + safespec's interval width")
    head = f"{'model':<38} {'bound':>6} {'states':>7} {'safespec reach':>15} {'storm':>11} {'|diff|':>9} {'safespec s':>10} {'storm s':>8} {'ratio':>6}"
    print(head)
    bad = 0
    ratios = []
    for m in models(tmp):
        for b in m["bounds"]:
            q, ts, ns, note = safespec_value(m, b, tmp)
            sv, tt, nt, snote = storm_value(m, b)
            states = f"{ns}" if ns == nt or nt is None else f"{ns}!={nt}"
            if m["spec"] and ns is not None and nt is not None and ns != nt:
                bad += 1  # the hand-written PRISM text is not the spec's model
            ratio = ts / tt if tt > 0 and q is not None or note == "infeasible" else float("nan")
            row = f"{m['name']:<38} {b:>6} {states:>7}"
            if note == "infeasible" and sv == "infeasible":
                ratios.append(ratio)
                print(f"{row} {'infeasible':>15} {'infeasible':>11} {'agree':>9} {ts:>10.3f} {tt:>8.3f} {ratio:>6.2f}")
                continue
            if q is None or not isinstance(sv, float):
                bad += 1
                print(f"{row} {note or '-':>15} {str(sv):>11}   DISAGREE/UNDECIDED {snote}")
                continue
            value = q.get("value", q["lower"])
            width = q["upper"] - q["lower"]
            ok = abs(value - sv) <= PRECISION + width
            bad += 0 if ok else 1
            ratios.append(ratio)
            print(
                f"{row} {value:>15.6f} {sv:>11.6f} {abs(value - sv):>9.2e} {ts:>10.3f} {tt:>8.3f} {ratio:>6.2f}"
                + (" (exact re-check)" if note == "exact" else "")
                + ("" if ok else "  DISAGREE")
            )
    good = [r for r in ratios if r == r]
    if good:
        good.sort()
        print(
            f"time ratio safespec / Storm: median {good[len(good) // 2]:.2f}, min {good[0]:.2f}, max {good[-1]:.2f}"
            " (safespec: wall time of the `pareto` process; Storm: parse + build + check inside its child,"
            " Python start-up and the stormpy import not counted)"
        )
    print(f"{bad} rows disagree or are undecided")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
