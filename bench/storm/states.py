#!/usr/bin/env python3
"""Reachable state and transition counts of safespec and Storm side by side.

For every QVBS instance in ../shared/benchmarks/qvbs/references.json with at most MAX_STATES
reachable states (default 10^6), builds the model from its PRISM file with the instance's
constants in Storm (stormpy's sparse builder, all labels, no property restriction) and in
safespec (`verify --prism FILE --const … --prop 'Pmax=? [ F false ]' --format json`), and
prints both counts. Exit 1 when a state count differs.

The "ref" column is the QVBS reference count, which is of the benchmark's JANI file: for a few
models (rabin, philosophers-mdp, pnueli-zuck, firewire.true) the PRISM original has more states,
and both tools build the PRISM original. safespec stops at 10 x MAX_STATES states, Storm after
$STORM_TIMEOUT seconds (default 120).

Usage: bench/storm/states.py [MAX_STATES]
       (binary: $SAFESPEC_BIN, default target/release/safespec; Python with stormpy:
        run it with bench/.venv/bin/python, which bench/storm/run.sh creates)
"""
import json
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
QVBS = os.path.normpath(os.path.join(ROOT, "..", "shared", "benchmarks", "qvbs"))
BIN = os.environ.get("SAFESPEC_BIN", os.path.join(ROOT, "target", "release", "safespec"))
MAX_STATES = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
# Storm's limit per instance (rabin.5's PRISM file has far more states than the QVBS JANI one).
TIMEOUT = int(os.environ.get("STORM_TIMEOUT", "120"))

STORM_CHILD = r'''
import sys, json, stormpy
path, consts = sys.argv[1], sys.argv[2]
prog = stormpy.parse_prism_program(path)
if consts:
    em = prog.expression_manager
    defs = {}
    for kv in consts.split(","):
        k, v = kv.split("=")
        if not prog.has_constant(k):
            continue  # a constant of the property file only
        var = prog.get_constant(k).expression_variable
        if v in ("true", "false"):
            defs[var] = em.boolean(v == "true")
        elif "." in v:
            defs[var] = em.rational(stormpy.Rational(v))
        else:
            defs[var] = em.integer(int(v))
    prog = prog.define_undefined_constants(defs)
prog = prog.substitute_constants()
model = stormpy.build_model(prog)
print(json.dumps({"states": model.nr_states, "transitions": model.nr_transitions,
                  "choices": model.nr_choices, "initial": len(model.initial_states)}))
'''


def const_string(params):
    out = []
    for k, v in params.items():
        v = "true" if v is True else "false" if v is False else str(v)
        out.append(f"{k}={v}")
    return ",".join(out)


def instances():
    """(tag, model path, constants, reference states) of every instance within MAX_STATES."""
    refs = json.load(open(os.path.join(QVBS, "references.json")))
    seen = set()
    for inst in refs:
        states = inst.get("states")
        if not isinstance(states, int) or states > MAX_STATES:
            continue
        model_file = inst["original"][0]
        path = os.path.join(QVBS, inst["model"], model_file)
        text = open(path).read()
        # Constants of the property file (eajs's B) are not the model's.
        params = {k: v for k, v in inst.get("params", {}).items() if re.search(rf"\bconst\b[^;]*\b{k}\b", text)}
        consts = const_string(params)
        key = (path, consts)
        if key in seen:
            continue
        seen.add(key)
        yield f"{inst['model']}/{model_file} {consts}".strip(), path, consts, states


def storm_counts(path, consts):
    p = subprocess.run(["timeout", str(TIMEOUT), sys.executable, "-c", STORM_CHILD, path, consts], capture_output=True, text=True)
    if p.returncode == 124:
        return None, [f"timed out after {TIMEOUT} s"]
    if p.returncode != 0:
        return None, p.stderr.strip().splitlines()[-1:] or ["?"]
    return json.loads(p.stdout.strip().splitlines()[-1]), None


def ours_counts(path, consts):
    cmd = [BIN, "verify", "--prism", path, "--prop", "Pmax=? [ F false ]", "--format", "json", "--max-states", str(10 * MAX_STATES)]
    if consts:
        cmd += ["--const", consts]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode not in (0, 1):
        return None, p.stderr.strip().splitlines()[:1] or ["?"]
    r = json.loads(p.stdout)
    return {"states": r["states"], "transitions": r["transitions"], "choices": r.get("choices"),
            "initial": r.get("initial_states")}, None


def main():
    differ = 0
    print(f"{'instance':58} {'ref':>9} {'storm':>9} {'safespec':>9} {'storm trans':>11} {'ours trans':>11} {'storm ch':>9} {'ours ch':>9}")
    for tag, path, consts, ref in instances():
        s, se = storm_counts(path, consts)
        o, oe = ours_counts(path, consts)
        st = s["states"] if s else "err"
        ot = o["states"] if o else "err"
        same = s is not None and o is not None and s["states"] == o["states"]
        differ += not same
        print(f"{tag:58} {ref:>9} {st:>9} {ot:>9} {s['transitions'] if s else '':>11} {o['transitions'] if o else '':>11}"
              f" {s['choices'] if s else '':>9} {o['choices'] if o else '':>9} {'' if same else 'DIFFER'}", flush=True)
        for e in (se, oe):
            if e:
                print(f"    {e[0][:150]}")
    print(f"{differ} instance(s) with a different state count")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
