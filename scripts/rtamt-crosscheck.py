#!/usr/bin/env python3
"""Cross-check `stlc monitor` against RTAMT (discrete-time offline) on random cases.

Generates random formulas over two signals (every operator RTAMT shares with stlc: predicates,
!, &&, ||, ->, <->, bounded and unbounded always/eventually/until/historically/once/since) and
random integer-valued traces (ties at comparison constants are frequent), evaluates each with
RTAMT and with `stlc monitor --full`, and compares the robustness at every sample.

Run through scripts/rtamt-crosscheck.sh, which makes a venv with rtamt. Development tool only:
the test suite never depends on Python.

    python3 rtamt-crosscheck.py --stlc target/debug/stlc --cases 300 --seed 1
"""

import argparse
import importlib.metadata
import csv
import json
import math
import os
import random
import subprocess
import sys
import tempfile

import rtamt

OPS_CMP = [">=", ">", "<=", "<"]


class Gen:
    def __init__(self, rng, max_lo=3, max_width=4):
        self.rng = rng
        self.max_lo = max_lo
        self.max_width = max_width

    def interval(self):
        lo = self.rng.randint(0, self.max_lo)
        hi = lo + self.rng.randint(0, self.max_width)
        return lo, hi

    def pred(self):
        """(rtamt text, stlc text)"""
        op = self.rng.choice(OPS_CMP)
        c = self.rng.randint(-3, 3)
        kind = self.rng.randint(0, 2)
        if kind == 0:
            e = "x"
        elif kind == 1:
            e = "y"
        else:
            e = "x - y"
        return f"({e} {op} {c})", f"({e} {op} {c})"

    def formula(self, depth):
        r = self.rng
        if depth == 0 or r.random() < 0.25:
            return self.pred()
        k = r.choice(
            ["not", "and", "or", "implies", "iff", "always", "eventually", "until",
             "historically", "once", "since", "always_u", "eventually_u", "until_u",
             "historically_u", "once_u", "since_u"]
        )
        a = self.formula(depth - 1)
        if k == "not":
            return f"not({a[0]})", f"!({a[1]})"
        if k in ("always", "eventually", "historically", "once"):
            lo, hi = self.interval()
            return f"{k}[{lo},{hi}]({a[0]})", f"{k}[{lo} s, {hi} s] ({a[1]})"
        if k in ("always_u", "eventually_u", "historically_u", "once_u"):
            op = k[:-2]
            return f"{op}({a[0]})", f"{op}[0 s, end] ({a[1]})"
        b = self.formula(depth - 1)
        if k == "and":
            return f"({a[0]}) and ({b[0]})", f"({a[1]}) && ({b[1]})"
        if k == "or":
            return f"({a[0]}) or ({b[0]})", f"({a[1]}) || ({b[1]})"
        if k == "implies":
            return f"({a[0]}) -> ({b[0]})", f"({a[1]}) -> ({b[1]})"
        if k == "iff":
            return f"({a[0]}) <-> ({b[0]})", f"({a[1]}) <-> ({b[1]})"
        if k in ("until", "since"):
            lo, hi = self.interval()
            return (f"({a[0]}) {k}[{lo},{hi}] ({b[0]})",
                    f"({a[1]}) {k}[{lo} s, {hi} s] ({b[1]})")
        op = k[:-2]
        return f"({a[0]}) {op} ({b[0]})", f"({a[1]}) {op}[0 s, end] ({b[1]})"


def rtamt_robustness(text, xs, ys):
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.declare_var("out", "float")
    spec.spec = f"out = {text}"
    spec.parse()
    out = spec.evaluate({"time": list(range(len(xs))), "x": list(xs), "y": list(ys)})
    return [v for _, v in out]


def stlc_robustness(stlc, workdir, text, xs, ys):
    stl = os.path.join(workdir, "case.stl")
    trace = os.path.join(workdir, "case.csv")
    full = os.path.join(workdir, "full.csv")
    with open(stl, "w") as f:
        f.write(f"period 1 s;\noutput x;\noutput y;\nspec phi = {text};\n")
    with open(trace, "w") as f:
        f.write("time,x,y\n")
        for k, (x, y) in enumerate(zip(xs, ys)):
            f.write(f"{k},{x},{y}\n")
    p = subprocess.run([stlc, "monitor", stl, "--trace", trace, "--full", full],
                       capture_output=True, text=True)
    if p.returncode not in (0, 1) or not os.path.exists(full):
        raise RuntimeError(f"stlc failed ({p.returncode}): {p.stderr}")
    with open(full) as f:
        rows = list(csv.DictReader(f))
    os.remove(full)
    return [float(r["phi.robustness"]) for r in rows]


def stlc_online_robustness(stlc, workdir, xs, ys):
    """The values `stlc monitor --follow --format jsonl` prints, by sample (the spec and
    trace written by `stlc_robustness`)."""
    stl = os.path.join(workdir, "case.stl")
    trace = os.path.join(workdir, "case.csv")
    with open(trace) as f:
        p = subprocess.run([stlc, "monitor", stl, "--follow", "--format", "jsonl"], stdin=f,
                           capture_output=True, text=True)
    if p.returncode not in (0, 1):
        raise RuntimeError(f"stlc --follow failed ({p.returncode}): {p.stderr}")
    values = {}
    for line in p.stdout.splitlines():
        v = json.loads(line)
        if "sample" in v:
            r = v["robustness"]
            values[v["sample"]] = float(r) if isinstance(r, str) else r
    return [values.get(k, math.nan) for k in range(len(xs))]


def same(a, b):
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= 1e-9


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--stlc", default="target/debug/stlc")
    ap.add_argument("--cases", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-len", type=int, default=12)
    ap.add_argument("--depth", type=int, default=3)
    ap.add_argument("--show", type=int, default=0, help="print the first N cases")
    ap.add_argument("--online", action="store_true",
                    help="also compare `stlc monitor --follow` (the online monitor)")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    gen = Gen(rng)
    agree = 0
    samples = 0
    failures = []
    with tempfile.TemporaryDirectory() as workdir:
        for case in range(args.cases):
            rt_text, stlc_text = gen.formula(args.depth)
            # RTAMT 0.4 cannot evaluate a one-sample trace (it needs a sampling interval).
            n = rng.randint(2, args.max_len)
            xs = [rng.randint(-4, 4) for _ in range(n)]
            ys = [rng.randint(-4, 4) for _ in range(n)]
            expected = rtamt_robustness(rt_text, xs, ys)
            got = stlc_robustness(args.stlc, workdir, stlc_text, xs, ys)
            if args.online:
                online = stlc_online_robustness(args.stlc, workdir, xs, ys)
                if not all(same(a, b) for a, b in zip(expected, online)):
                    got = online
            samples += n
            if case < args.show:
                print(f"case {case}: `{stlc_text}` x={xs} y={ys}\n  stlc={got}")
            if len(expected) == len(got) and all(same(a, b) for a, b in zip(expected, got)):
                agree += 1
            else:
                failures.append((case, rt_text, stlc_text, xs, ys, expected, got))
    version = importlib.metadata.version("rtamt")
    mode = "offline and online" if args.online else "offline"
    print(f"rtamt {version} cross-check ({mode}): {agree}/{args.cases} cases agree "
          f"at every sample ({samples} samples in all, seed {args.seed})")
    for case, rt_text, stlc_text, xs, ys, expected, got in failures[:10]:
        print(f"case {case}: rtamt `{rt_text}`\n  stlc `{stlc_text}`\n  x={xs} y={ys}\n"
              f"  rtamt={expected}\n  stlc ={got}")
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
