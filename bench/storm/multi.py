#!/usr/bin/env python3
"""Constrained-optimal policies against Storm's multi-objective model checking, in one run.

For each model and bound b: safespec imports the PRISM file and runs
`safespec pareto SPEC --objectives GOAL,UNSAFE --bound b --format json` (the occupancy LP, its
policy re-checked on the induced chain), and Storm (stormpy) checks
`multi(Pmax=? [ !"UNSAFE" U "GOAL" ], P<=b [ F "UNSAFE" ])`. Prints both values, their
difference, both wall times and the ratio. Models: a hand-made shortcut MDP with the exact
front 0.5 + 4b (b <= 0.1), the bench's slippery gridworld N = 10, and QVBS consensus.2.
(Storm's multi-objective check did not finish the N = 30 gridworld in 300 s here.)

Usage: bench/storm/multi.py            (run by bench/storm/run.sh, or directly with a Python
that has stormpy; SAFESPEC_BIN picks the binary, default target/release/safespec)
"""
import json
import os
import subprocess
import sys
import tempfile
import time

import stormpy

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
BIN = os.environ.get("SAFESPEC_BIN", os.path.join(ROOT, "target", "release", "safespec"))
QVBS = os.path.join(ROOT, "..", "shared", "benchmarks", "qvbs")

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


def safespec_value(prism, consts, goal, unsafe, bound, tmp):
    spec = os.path.join(tmp, "model.safe")
    args = [BIN, "import", prism, "--unsafe", unsafe, "--goal", goal]
    if consts:
        args += ["--const", consts]
    with open(spec, "w") as f:
        subprocess.run(args, stdout=f, stderr=subprocess.DEVNULL, check=True)
    t = time.time()
    out = subprocess.run([BIN, "pareto", spec, "--bound", str(bound), "--format", "json"], capture_output=True, text=True)
    dt = time.time() - t
    if out.returncode not in (0, 1):
        return None, dt, out.stderr.strip().splitlines()[:1]
    d = json.loads(out.stdout)
    if not d.get("feasible"):
        return None, dt, ["infeasible"]
    return d["chosen"]["recheck"]["reach"], dt, None


def storm_value(prism, consts, goal, unsafe, bound):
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
    f = f'multi(Pmax=? [ !"{unsafe}" U "{goal}" ], P<={bound} [ F "{unsafe}" ])'
    props = stormpy.parse_properties(f, prog)
    model = stormpy.build_model(prog, props)
    r = stormpy.model_checking(model, props[0])
    text = str(r).strip()
    if text in ("{false}", "false"):
        return "infeasible", time.time() - t
    v = r.get_values()[model.initial_states[0]] if hasattr(r, "get_values") else float(text)
    return v, time.time() - t


def main():
    tmp = tempfile.mkdtemp()
    shortcut = os.path.join(tmp, "shortcut.prism")
    with open(shortcut, "w") as f:
        f.write(SHORTCUT)
    models = [("shortcut (exact 0.5 + 4b)", shortcut, "", "goal", "crash", [0.01, 0.05, 0.1])]
    for n in (10,):
        prefix = os.path.join(tmp, f"grid{n}")
        subprocess.run([sys.executable, os.path.join(ROOT, "bench", "gridworld.py"), str(n), prefix], check=True, stdout=subprocess.DEVNULL)
        models.append((f"gridworld N={n}", prefix + ".prism", "", "goal", "hole", [0.001, 0.05]))
    models.append(("consensus.2 K=2", os.path.join(QVBS, "consensus", "consensus.2.prism"), "K=2", "finished", "all_coins_equal_1", [0.1, 0.3]))
    print(f"{'model':<28} {'bound':>6} {'safespec reach':>16} {'storm':>12} {'|diff|':>9} {'safespec s':>10} {'storm s':>8} {'ratio':>6}")
    for name, path, consts, goal, unsafe, bounds in models:
        for b in bounds:
            q, ts, err = safespec_value(path, consts, goal, unsafe, b, tmp)
            try:
                sv, tt = storm_value(path, consts, goal, unsafe, b)
            except Exception as e:  # noqa: BLE001 (report and go on)
                sv, tt = None, float("nan")
                err = (err or []) + [f"storm: {e}"]
            if q is None and sv == "infeasible" and err == ["infeasible"]:
                print(f"{name:<28} {b:>6} {'infeasible':>16} {'infeasible':>12} {'agree':>9} {ts:>10.3f} {tt:>8.3f} {ts / tt:>6.2f}")
                continue
            if q is None or sv is None or isinstance(sv, str):
                print(f"{name:<28} {b:>6} {'-':>16} {str(sv):>12}   {err}")
                continue
            value = q.get("value", float("nan"))
            inside = q["lower"] - 1e-4 <= sv <= q["upper"] + 1e-4
            print(
                f"{name:<28} {b:>6} {value:>16.6f} {sv:>12.6f} {abs(value - sv):>9.2e} {ts:>10.3f} {tt:>8.3f} {ts / tt:>6.2f}"
                + ("" if inside else "  (storm outside safespec's bounds ± 1e-4)")
            )


if __name__ == "__main__":
    main()
