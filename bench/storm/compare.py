#!/usr/bin/env python3
"""Run Storm (stormpy, sparse engine) and safespec on the same PRISM models.

For each model: Pmax/Pmin(F label) and, with a goal, Pmax(!label U goal) at the initial state;
build and check times; peak RSS of each tool (each runs in its own child process). Prints both
values, their agreement and the safespec/Storm time and memory ratios.

Storm runs twice when its first run fails: first with stormpy's default environment (since
stormpy 2.0 a *sound* method, optimistic value iteration), then, if that does not finish, with a
fresh `stormpy.Environment()`, whose minmax method is plain value iteration: fast, but its
stopping rule is not sound. That second value is checked against safespec's proven bounds.

With SAFESPEC_BASELINE=PATH, each model is also run with that binary (same arguments) and its
ratios to the same Storm run are printed on a `baseline` line (before/after in one run).
"""
import json, os, subprocess, sys, time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
SAFESPEC = os.environ.get("SAFESPEC_BIN", os.path.join(ROOT, "target", "release", "safespec"))
# SAFESPEC_BASELINE=PATH: also time that (older) binary on each model, in the same run and
# against the same Storm measurement, and print its ratios next to the current ones.
BASELINE = os.environ.get("SAFESPEC_BASELINE", "")

STORM_CHILD = r'''
import sys, time, json, stormpy
path, consts, label, goal, mode = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5]
t0, c0 = time.time(), time.process_time()
prog = stormpy.parse_prism_program(path)
if goal:
    props = ['Pmax=? [ !"%s" U "%s" ]' % (label, goal)]
else:
    props = ['Pmax=? [ F "%s" ]' % label, 'Pmin=? [ F "%s" ]' % label]
if consts:
    em = prog.expression_manager
    defs = {}
    for kv in consts.split(","):
        k, v = kv.split("=")
        var = prog.get_constant(k).expression_variable
        if v in ("true", "false"):
            defs[var] = em.boolean(v == "true")
        elif "." in v:
            defs[var] = em.rational(stormpy.Rational(v))
        else:
            defs[var] = em.integer(int(v))
    prog = prog.define_undefined_constants(defs).substitute_constants()
formulas = stormpy.parse_properties(";".join(props), prog)
model = stormpy.build_model(prog, formulas)
t1, c1 = time.time(), time.process_time()
vals = []
init = model.initial_states[0]
for f in formulas:
    if mode == "default":
        r = stormpy.model_checking(model, f)
    else:
        env = stormpy.Environment()
        if mode == "vi-tight":
            mm = env.solver().min_max
            mm = mm() if callable(mm) else mm
            mm.precision = stormpy.Rational("1e-12")
        r = stormpy.model_checking(model, f, environment=env)
    vals.append(r.get_value(init))
t2, c2 = time.time(), time.process_time()
print(json.dumps({"states": model.nr_states, "transitions": model.nr_transitions, "values": vals,
                  "build": t1 - t0, "check": t2 - t1, "cpu_build": c1 - c0, "cpu_check": c2 - c1}))
'''


def run_child(cmd):
    t0 = time.time()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out, err = p.communicate()
    _, status, ru = os.wait4(p.pid, 0) if False else (None, p.returncode, None)
    return out.decode(), err.decode(), p.returncode, time.time() - t0


def measure(cmd):
    """Run cmd; return (stdout, stderr, rc, wall seconds, peak RSS MiB)."""
    t0 = time.time()
    pid = os.fork()
    if pid == 0:
        import tempfile
        os.execvp(cmd[0], cmd)
    _, status, ru = os.wait4(pid, 0)
    return status, time.time() - t0, ru.ru_maxrss / 1024.0


def run(cmd):
    t0 = time.time()
    outf, errf = "/tmp/_bench_out.txt", "/tmp/_bench_err.txt"
    with open(outf, "w") as o, open(errf, "w") as e:
        pid = os.fork()
        if pid == 0:
            os.dup2(o.fileno(), 1)
            os.dup2(e.fileno(), 2)
            os.execvp(cmd[0], cmd)
        _, status, ru = os.wait4(pid, 0)
    wall = time.time() - t0
    run.cpu = ru.ru_utime + ru.ru_stime  # the last child's user + system CPU seconds
    return open(outf).read(), open(errf).read(), os.waitstatus_to_exitcode(status), wall, ru.ru_maxrss / 1024.0


def main():
    models = json.load(open(sys.argv[1])) if len(sys.argv) > 1 else []
    py = os.path.join(ROOT, "bench", ".venv", "bin", "python")
    worst = 0.0
    for m in models:
        print(f"running {m['name']} ...", flush=True)
        path, consts, label, goal = m["path"], m.get("consts", ""), m["label"], m.get("goal", "")
        storm, storm_mode = None, "default (sound)"
        for mode, limit in (("default", m.get("sound_timeout", 240)), ("vi", 900)):
            so, se, rc, wall_s, mem_s = run(["timeout", str(limit), py, "-c", STORM_CHILD, path, consts, label, goal, mode])
            cpu_s = run.cpu
            if rc == 0:
                storm = json.loads(so.strip().splitlines()[-1])
                storm_mode = "default (sound)" if mode == "default" else "plain value iteration (unsound stopping rule)"
                break
            why = f"timed out after {limit} s" if rc == 124 else se.strip()[-400:]
            print(f"{m['name']}: storm {mode} failed: {why} (wall {wall_s:.1f} s)")
        cmd = [SAFESPEC, "verify", "--prism", path, "--label", label, "--format", "json", "--stats"]
        if goal:
            cmd += ["--goal", goal, "--reach-avoid-only"]
        if consts:
            cmd += ["--const", consts]
        oo, oe, rc, wall_o, mem_o = run(["timeout", "240"] + cmd)
        cpu_o = run.cpu
        if rc != 0:
            print(f"{m['name']}: safespec failed: {oe.strip()[-400:]}")
            continue
        ours = json.loads(oo)
        stats = dict(l.split() for l in oe.strip().splitlines() if len(l.split()) == 2)
        keys = ["reach_avoid_max"] if goal else ["pmax", "pmin"]
        if storm is None:
            tb, tc = float(stats.get("build_seconds", "nan")), float(stats.get("check_seconds", "nan"))
            print(f"{m['name']}: safespec alone: states {ours['states']}, transitions {ours['transitions']}, build {tb:.3f}s check {tc:.3f}s (process {wall_o:.3f}s, peak RSS {mem_o:.0f} MiB)")
            for k in keys:
                print(f"  {k:16} safespec {ours[k]['value']:.10f} [{ours[k]['lower']:.10f}, {ours[k]['upper']:.10f}]")
            continue
        diffs = [abs(ours[k]["value"] - v) for k, v in zip(keys, storm["values"])]
        # Agreement: how far Storm's value lies outside safespec's proven interval (0 inside).
        outside = lambda k, v: max(0.0, ours[k]["lower"] - v, v - ours[k]["upper"])
        agreement = [outside(k, v) for k, v in zip(keys, storm["values"])]
        tb, tc = float(stats.get("build_seconds", "nan")), float(stats.get("check_seconds", "nan"))
        print(f"{m['name']}: states {ours['states']} (storm {storm['states']}), transitions {ours['transitions']} (storm {storm['transitions']}); storm solver: {storm_mode}")
        for k, v, d in zip(keys, storm["values"], diffs):
            inside = ours[k]["lower"] <= v <= ours[k]["upper"]
            print(f"  {k:16} safespec {ours[k]['value']:.12g} [{ours[k]['lower']:.12g}, {ours[k]['upper']:.12g}]  storm {v:.12g}  |diff| {d:.2e}  storm {'inside' if inside else 'OUTSIDE'} safespec's proven bounds")
        if storm_mode.startswith("plain") and ours["states"] <= 100_000:
            so, se, rc, _, _ = run(["timeout", "600", py, "-c", STORM_CHILD, path, consts, label, goal, "vi-tight"])
            if rc == 0:
                tight = json.loads(so.strip().splitlines()[-1])
                agreement = [outside(k, v) for k, v in zip(keys, tight["values"])]
                for k, v, d in zip(keys, tight["values"], agreement):
                    print(f"  {k:16} storm with precision 1e-12: {v:.12g}  |diff| to safespec {d:.2e} (check only, not timed; used for the agreement line)")
        elif storm_mode.startswith("plain"):
            print("  (no Storm value at precision 1e-12: model too large for that check)")
        worst = max([worst] + agreement)
        st = storm["build"] + storm["check"]
        print(f"  time: safespec build {tb:.3f}s check {tc:.3f}s (process {wall_o:.3f}s); storm build {storm['build']:.3f}s check {storm['check']:.3f}s (process {wall_s:.3f}s)")
        print(f"  ratio safespec/storm: build+check {(tb + tc) / st:.3f}, process wall {wall_o / wall_s:.3f}, process CPU {cpu_o:.2f} s / {cpu_s:.2f} s = {cpu_o / cpu_s:.3f}, peak RSS {mem_o:.0f} MiB / {mem_s:.0f} MiB = {mem_o / mem_s:.3f}")
        if BASELINE:
            bo, be, brc, wall_b, mem_b = run(["timeout", "240", BASELINE] + cmd[1:])
            cpu_b = run.cpu
            if brc != 0:
                print(f"  baseline failed: {be.strip()[-300:]}")
            else:
                bstats = dict(l.split() for l in be.strip().splitlines() if len(l.split()) == 2)
                bb = float(bstats.get("build_seconds", "nan")) + float(bstats.get("check_seconds", "nan"))
                same = "same values" if json.loads(bo) == ours else "DIFFERENT output"
                print(f"  baseline/storm:       build+check {bb / st:.3f}, process wall {wall_b / wall_s:.3f}, process CPU {cpu_b:.2f} s / {cpu_s:.2f} s = {cpu_b / cpu_s:.3f}, peak RSS {mem_b:.0f} MiB / {mem_s:.0f} MiB = {mem_b / mem_s:.3f} ({same})")
    print(f"max distance of Storm's values from safespec's proven intervals: {worst:.2e} ({'agree' if worst <= 1e-6 else 'DISAGREE'} within 1e-6; Storm at precision 1e-12 where its default-precision value was unsound)")


STORM_PROPS_CHILD = r"""
import sys, time, json, stormpy
path, consts, props = sys.argv[1], sys.argv[2], sys.argv[3]
t0, c0 = time.time(), time.process_time()
prog = stormpy.parse_prism_program(path)
if consts:
    em = prog.expression_manager
    defs = {}
    for kv in consts.split(","):
        k, v = kv.split("=")
        var = prog.get_constant(k).expression_variable
        if v in ("true", "false"):
            defs[var] = em.boolean(v == "true")
        elif "." in v:
            defs[var] = em.rational(stormpy.Rational(v))
        else:
            defs[var] = em.integer(int(v))
    prog = prog.define_undefined_constants(defs)
prog = prog.substitute_constants()
formulas = stormpy.parse_properties(props, prog)
model = stormpy.build_model(prog, formulas)
t1, c1 = time.time(), time.process_time()
vals = []
init = model.initial_states[0]
for f in formulas:
    r = stormpy.model_checking(model, f)
    vals.append(r.get_value(init) if hasattr(r, "get_value") else None)
t2, c2 = time.time(), time.process_time()
print(json.dumps({"states": model.nr_states, "transitions": model.nr_transitions,
                  "cpu_build": c1 - c0, "cpu_check": c2 - c1, "values": [v if v is None or isinstance(v, (bool, int, float)) else float(v) for v in vals],
                  "build": t1 - t0, "check": t2 - t1}))
"""


def qvbs_instances(max_states):
    """(tag, model path, model constants, props file) of every QVBS instance within max_states."""
    import re
    qvbs = os.path.normpath(os.path.join(ROOT, "..", "shared", "benchmarks", "qvbs"))
    refs = json.load(open(os.path.join(qvbs, "references.json")))
    seen = set()
    for inst in refs:
        states = inst.get("states")
        if not isinstance(states, int) or states > max_states:
            continue
        model_file, props_file = inst["original"]
        path = os.path.join(qvbs, inst["model"], model_file)
        text = open(path).read()
        params = {k: v for k, v in inst.get("params", {}).items() if re.search(rf"\bconst\b[^;]*\b{k}\b", text)}
        consts = ",".join(f"{k}={'true' if v is True else 'false' if v is False else v}" for k, v in params.items())
        if (path, consts) in seen:
            continue
        seen.add((path, consts))
        yield f"{inst['model']}/{model_file} {consts}".strip(), path, consts, os.path.join(qvbs, inst["model"], props_file)


_supported = {}


def supported_props(path, consts, props_file):
    """The named properties of props_file that safespec accepts (each tried alone; refusals
    happen before the model is built, so `--max-states 1` keeps this cheap)."""
    import re, tempfile
    key = (os.path.dirname(path), props_file)
    if key in _supported:
        return _supported[key]
    lines = [l.strip() for l in open(props_file)]
    # A property-file constant without a value (eajs's `const int B;`) is left out: the
    # properties that need it are then refused and not timed, for either tool.
    const_lines = [l for l in lines if l.startswith("const ") and "=" in l]
    text = " ".join(l for l in lines if not l.startswith("//") and not l.startswith("const "))
    props = [p.strip() for p in re.split(r';|(?="[^"]+"\s*:)', text) if p.strip()]
    ok = []
    with tempfile.TemporaryDirectory() as d:
        for prop in props:
            f = os.path.join(d, "one.props")
            open(f, "w").write("\n".join(const_lines + [prop]) + "\n")
            cmd = [SAFESPEC, "verify", "--prism", path, "--props", f, "--max-states", "1", "--format", "json"]
            if consts:
                cmd += ["--const", consts]
            p = subprocess.run(cmd, capture_output=True, text=True)
            if "E0520" in p.stderr or p.returncode in (0, 1):
                ok.append(prop)
    _supported[key] = ok
    return ok


def main_qvbs(max_states):
    """Build+check time of safespec vs Storm on every QVBS instance within max_states, with
    the properties of the instance's file that safespec supports (the same list for both)."""
    import tempfile
    py = os.path.join(ROOT, "bench", ".venv", "bin", "python")
    rows, rows_b = [], []
    print("b+c: build+check seconds as each tool reports its phases (wall clock); cpu: safespec's whole-process CPU"
          " seconds vs Storm's build+check CPU seconds (time.process_time, Python startup excluded); RSS: peak resident"
          " memory of each process (Storm's includes the Python interpreter and stormpy)")
    print(f"{'instance':52} {'states':>8} {'props':>5} {'ours b+c':>9} {'storm b+c':>9} {'ratio':>6} {'ours cpu':>9} {'storm cpu':>9} {'ratio':>6} {'RSS ratio':>9}")
    import re
    only = re.compile(os.environ.get("QVBS_ONLY", ""))
    for tag, path, consts, props_file in qvbs_instances(max_states):
        if not only.search(tag):
            continue
        props = supported_props(path, consts, props_file)
        if not props:
            print(f"{tag:52} no supported property")
            continue
        with tempfile.TemporaryDirectory() as d:
            f = os.path.join(d, "bench.props")
            open(f, "w").write("\n".join(props) + "\n")
            cmd = [SAFESPEC, "verify", "--prism", path, "--props", f, "--format", "json", "--stats", "--max-states", str(10 * max_states)]
            if consts:
                cmd += ["--const", consts]
            oo, oe, rc, wall_o, mem_o = run(cmd)
            cpu_o = run.cpu
        if rc not in (0, 1):
            print(f"{tag:52} safespec failed: {oe.strip()[-300:]}")
            continue
        stats = dict(l.split() for l in oe.strip().splitlines() if len(l.split()) == 2)
        ours = float(stats["build_seconds"]) + float(stats["check_seconds"])
        # Storm reads `"name": formula` lines; names are kept.
        so, se, rc, wall_s, mem_s = run([py, "-c", STORM_PROPS_CHILD, path, consts, ";".join(props)])
        if rc != 0:
            print(f"{tag:52} storm failed: {se.strip()[-300:]}")
            continue
        storm = json.loads(so.strip().splitlines()[-1])
        st = storm["build"] + storm["check"]
        st_cpu = storm["cpu_build"] + storm["cpu_check"]
        states = json.loads(oo)["states"]
        r, rc_ = ours / st, cpu_o / max(st_cpu, 1e-3)
        rows.append((tag, r, rc_))
        print(f"{tag:52} {states:>8} {len(props):>5} {ours:>9.3f} {st:>9.3f} {r:>6.2f} {cpu_o:>9.3f} {st_cpu:>9.3f} {rc_:>6.2f} {mem_o / mem_s:>9.2f}", flush=True)
        if BASELINE:
            with tempfile.TemporaryDirectory() as d:
                f = os.path.join(d, "bench.props")
                open(f, "w").write("\n".join(props) + "\n")
                bo, be, brc, _, mem_b = run([BASELINE] + cmd[1:5] + [f] + cmd[6:])
                cpu_b = run.cpu
            if brc not in (0, 1):
                print(f"{'  baseline':52} failed: {be.strip()[-300:]}")
            else:
                bstats = dict(l.split() for l in be.strip().splitlines() if len(l.split()) == 2)
                bb = float(bstats["build_seconds"]) + float(bstats["check_seconds"])
                # `at` names the temporary properties file, which differs between the runs.
                strip = lambda o: {**o, "properties": [{k: v for k, v in p.items() if k != "at"} for p in o.get("properties", [])]}
                same = "" if strip(json.loads(bo)) == strip(json.loads(oo)) else "  DIFFERENT output"
                rows_b.append((tag, bb / st, cpu_b / max(st_cpu, 1e-3)))
                print(f"{'  baseline':52} {'':>8} {'':>5} {bb:>9.3f} {'':>9} {bb / st:>6.2f} {cpu_b:>9.3f} {'':>9} {cpu_b / max(st_cpu, 1e-3):>6.2f} {mem_b / mem_s:>9.2f}{same}", flush=True)
    for who, rs in (("safespec", rows), ("baseline", rows_b)):
        for k, what in ((1, "build+check wall"), (2, "CPU")):
            if not rs:
                continue
            worst = max(rs, key=lambda x: x[k])
            over = [t for t in rs if t[k] > 1.0]
            print(f"{what} ratio {who}/storm: worst {worst[k]:.2f} ({worst[0]}); {len(over)} of {len(rs)} instances above 1x")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--qvbs":
        main_qvbs(int(sys.argv[2]) if len(sys.argv) > 2 else 1_000_000)
        sys.exit(0)
    main()

