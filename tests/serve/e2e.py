"""End-to-end tests of `stlc serve` against the OPC UA test plant of scripts/serve-plant.py
(asyncua, loopback): the two-zone building, a 600 s sample in 0.2 s, and the paper's
warm-water plant (`warm_water20`), a 60 s sample in 0.2 s.

Each case starts the plant, runs `stlc serve` for a number of periods, and checks the client's
trace, the server-side trace and `stlc monitor`'s verdicts; the clean runs are compared with
`stlc mpc`'s simulated closed loop of the same model (the plant simulated exactly).

    python tests/serve/e2e.py STLC_BIN [CASE ...]        (scripts/serve-tests.sh runs it)
"""

import csv
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SPEC = os.path.join(ROOT, "specs", "two_zones.stl")
MODEL = os.path.join(ROOT, "models", "two_zones.toml")
FORECAST = os.path.join(ROOT, "data", "outside_24h.csv")
CONFIG = os.path.join(ROOT, "tests", "serve", "two_zones.toml")
PLANT = os.path.join(ROOT, "scripts", "serve-plant.py")
X0 = "16,17"
HORIZON = "12"
COST = ["--track", "t1=21", "--track", "t2=21", "--effort", "q1=0.01", "--effort", "q2=0.01"]
# The plan's deadline in `stlc serve` (period 0.2 s less the 0.05 s write reserve): the
# reference run gets the same, so that both take the same path through the solver.
DEADLINE = "0.15"
REQUIREMENTS = ["shared_source", "warm_up", "not_too_warm", "priority"]
# The closed loops agree to the solver's tolerance: the plant is the same ZOH model (sampled
# by the server in Python, by stlc in Rust, equal to ~1e-15), the controller the same code.
TOLERANCE = 1e-6
PASSWORD = "correct horse battery staple"

STLC = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target", "release", "stlc")
PYTHON = sys.executable


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


class Plant:
    def __init__(self, work, port, *extra, secure=None, source=("--model", MODEL),
                 forecast=FORECAST, x0=X0, horizon=HORIZON, requirements=REQUIREMENTS):
        self.trace = os.path.join(work, "server.csv")
        cmd = [PYTHON, PLANT, *source, "--forecast", forecast, "--x0", x0,
               "--horizon", horizon, "--port", str(port), "--trace", self.trace]
        cmd += [a for r in requirements for a in ("--verdict", r)]
        cmd += list(extra)
        if secure:
            cmd += ["--secure", secure]
        env = dict(os.environ, STLC_TEST_PASSWORD=PASSWORD)
        self.log = open(os.path.join(work, "server.log"), "w")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.log, text=True, env=env)
        line = self.proc.stdout.readline()
        if line.strip() != "ready":
            raise RuntimeError(f"the plant did not start: {line!r}")

    def stop(self):
        self.proc.terminate()
        self.proc.wait(timeout=10)
        self.log.close()


def config(work, port, security, template=CONFIG):
    with open(template) as f:
        text = f.read().replace("127.0.0.1:48400", f"127.0.0.1:{port}")
    path = os.path.join(work, "plant.toml")
    with open(path, "w") as f:
        f.write(text + "\n" + security)
    return path


INSECURE = '[security]\nmode = "None"\npolicy = "None"\n'


def secure_setup(work, trust=True, password=PASSWORD):
    certs = os.path.join(work, "server-pki")
    subprocess.run([PYTHON, PLANT, "--model", MODEL, "--x0", X0, "--make-certificate", certs], check=True)
    pki = os.path.join(work, "pki")
    os.makedirs(os.path.join(pki, "trusted"), exist_ok=True)
    if trust:
        # async-opcua finds a trusted certificate by its file name: `CN=<name> [<sha1>].der`,
        # the name it gives the server's certificate in `rejected/` on a first connection.
        with open(os.path.join(certs, "server_cert.der"), "rb") as f:
            der = f.read()
        name = f"CN=stlc test plant [{hashlib.sha1(der).hexdigest()}].der"
        with open(os.path.join(pki, "trusted", name), "wb") as f:
            f.write(der)
    secret = os.path.join(work, "password.txt")
    with open(secret, "w") as f:
        f.write(password + "\n")
    security = (
        '[security]\nmode = "SignAndEncrypt"\npolicy = "Basic256Sha256"\n'
        f'pki_dir = "{pki}"\nuser = "operator"\npassword_file = "{secret}"\n'
    )
    return certs, security


def serve(work, cfg, periods, insecure):
    trace = os.path.join(work, "serve.csv")
    cmd = [STLC, "serve", SPEC, "--model", MODEL, "--config", cfg, "--horizon", HORIZON,
           *COST, "--periods", str(periods), "--trace", trace]
    if insecure:
        cmd.append("--insecure")
    started = time.monotonic()
    run = subprocess.run(cmd, capture_output=True, text=True)
    took = time.monotonic() - started
    with open(trace) as f:
        text = f.read()
    for where in (text, run.stdout, run.stderr):
        expect(PASSWORD not in where and "not the password" not in where, "a secret in the output")
    return run, trace, took


def monitor(trace):
    return subprocess.run([STLC, "monitor", SPEC, "--trace", trace], capture_output=True, text=True)


def reference(work, periods):
    out = os.path.join(work, "reference")
    subprocess.run([STLC, "mpc", SPEC, "--plant", MODEL, "--model", MODEL, "--forecast", FORECAST,
                    "--duration", f"{600 * periods} s", "--horizon", HORIZON, "--x0", X0, *COST,
                    "--deadline", DEADLINE, "--no-plots", "--out", out],
                   check=True, capture_output=True, text=True)
    return rows(os.path.join(out, "signals.csv"))


def compare(served, ref, periods):
    worst = 0.0
    for k in range(periods):
        s, r = served[k], ref[k]
        for col, rcol in [("t1", "x:t1"), ("t2", "x:t2"), ("q1", "q1"), ("q2", "q2")]:
            d = abs(float(s[col]) - float(r[rcol]))
            worst = max(worst, d)
            assert d <= TOLERANCE, f"sample {k}, `{col}`: served {s[col]}, stlc mpc {r[rcol]}"
    return worst


def expect(cond, message):
    if not cond:
        raise AssertionError(message)


def clean(work, port, periods, secure=False):
    if secure:
        certs, security = secure_setup(work)
        plant = Plant(work, port, secure=certs)
    else:
        security = INSECURE
        plant = Plant(work, port)
    try:
        run, trace, took = serve(work, config(work, port, security), periods, insecure=not secure)
    finally:
        plant.stop()
    expect(run.returncode == 0, f"stlc serve exited {run.returncode}: {run.stderr}{run.stdout}")
    served = rows(trace)
    expect(len(served) == periods, f"{len(served)} rows")
    expect(all(r["fault"] == "" and r["write"] == "ok" for r in served), "a fault in a clean run")
    server = rows(plant.trace)
    expect(len(server) == periods, f"{len(server)} server rows")
    for name in (trace, plant.trace):
        m = monitor(name)
        expect(m.returncode == 0, f"stlc monitor on {name}: {m.returncode}\n{m.stdout}{m.stderr}")
    # The server's trace is what the plant got: the same inputs as the client's trace.
    for s, c in zip(server, served):
        for col in ("q1", "q2", "t1", "t2"):
            expect(abs(float(s[col]) - float(c[col])) <= 1e-12, f"server and client differ in {col}")
    worst = compare(served, reference(work, periods), periods)
    late = sum(r["late"] == "1" for r in served)
    return f"{periods} periods in {took:.1f} s, {late} late, largest difference from stlc mpc {worst:.1e}"


def faulty(work, port, periods, plant_args, check, secure=False, trust=True, insecure=True,
           password=PASSWORD):
    if secure:
        certs, security = secure_setup(work, trust=trust, password=password)
        plant = Plant(work, port, *plant_args, secure=certs)
        insecure = False
    else:
        security = INSECURE
        plant = Plant(work, port, *plant_args)
    try:
        run, trace, took = serve(work, config(work, port, security), periods, insecure=insecure)
    finally:
        plant.stop()
    served = rows(trace)
    expect(run.returncode in (0, 1), f"stlc serve exited {run.returncode}: {run.stderr}")
    expect(len(served) == periods, f"{len(served)} rows of {periods}: a cycle lost from the trace")
    server = rows(plant.trace)
    return check(served, server, run) + f" ({took:.1f} s)"


def freeze(served, server, run):
    # The state nodes keep their value from cycle 5 for 3 cycles: unchanged for 3 periods at 7.
    codes = [r["fault"].split(" ")[0] for r in served]
    expect(codes[7] == "stale", f"cycle 7: {codes[7]!r}")
    expect(all(c == "" for c in codes[:7]), f"{codes[:7]}")
    expect(served[7]["q1"] == "0" and served[7]["q2"] == "0", "the safe input")
    expect(server[7]["status"] == "fault", "the status node")
    expect(all(c == "" for c in codes[8:]) and served[-1]["status"] != "fault", f"{codes[8:]}")
    expect(run.returncode == 1, "a run with faults exits 1")
    return "stale at cycle 7, safe input, resumed at 8"


def out_of_range(served, server, run):
    expect(served[5]["fault"].startswith("out_of_range t1: 99"), served[5]["fault"])
    expect(server[5]["status"] == "fault", "the status node")
    expect(all(r["fault"] == "" for i, r in enumerate(served) if i != 5), "one fault")
    return f"`{served[5]['fault']}` at cycle 5, resumed at 6"


def bad_status(served, server, run):
    expect(served[5]["fault"].startswith("bad_status t2: 0x"), served[5]["fault"])
    expect(all(r["fault"] == "" for i, r in enumerate(served) if i != 5), "one fault")
    return f"`{served[5]['fault']}` at cycle 5, resumed at 6"


def refused(served, server, run):
    expect(all(r["write"].startswith("refused ns=2;s=q1 0x") for r in served), served[0]["write"])
    expect(all(r["fault"] == "" for r in served), "a refused write is not a fault")
    expect(run.returncode == 1, "a run with refused writes exits 1")
    return f"every write of q1 refused ({served[0]['write']}), the run completed"


def restart(served, server, run):
    codes = [r["fault"].split(" ")[0].rstrip(":") for r in served]
    lost = [i for i, c in enumerate(codes) if c == "connection"]
    expect(lost and lost[0] == 5, f"{codes}")
    expect(codes[-1] == "" and served[-1]["status"] != "fault", f"{codes}")
    back = lost[-1] + 1
    return f"connection lost at cycles {lost[0]}-{lost[-1]}, planning again from {back}"


def wrong_certificate(served, server, run):
    codes = [r["fault"].split(" ")[0].rstrip(":") for r in served]
    expect(all(c == "connection" for c in codes), f"{codes}")
    expect(not server, "nothing reached the plant")
    return f"every cycle a connection fault: {served[0]['fault'][:90]}"


# The paper's warm-water plant (docs/plant.md: `reconstructed`, heat pump, two pipes and a
# three-layer tank; nonlinear) behind the server, stepped by the library through the Python
# package, a 60 s sample in 0.2 s; the controller is the paper's: its Koopman predictor
# (`stlc fit`'s default, 16 observables), cost and horizon (configs/paper.toml), and its
# requirements for an open-ended loop (specs/warm_water_open.stl: a server loop has no `end`,
# and `specs/warm_water.stl`'s `always[t_start, end]` is refused without one).
WW_SPEC = os.path.join(ROOT, "specs", "warm_water_open.stl")
WW_CONFIG = os.path.join(ROOT, "tests", "serve", "warm_water.toml")
WW_MPC = os.path.join(ROOT, "configs", "paper.toml")
WW_X0 = "15"  # degC in every component, the paper's
WW_W = 10.0  # degC, the paper's outside temperature
WW_STATES = ["x1", "x2", "x3", "x4", "x5", "x6"]


def warm_water(work, port, periods):
    predictor = os.path.join(work, "predictor.json")
    subprocess.run([STLC, "fit", "--no-validate", "--out", predictor], check=True,
                   capture_output=True, text=True)
    outside = os.path.join(work, "outside.csv")
    with open(outside, "w") as f:
        f.write(f"t,w\n0,{WW_W}\n{60 * (periods + 20)},{WW_W}\n")
    plant = Plant(work, port, source=("--plant", "reconstructed", "--period", "60"),
                  forecast=outside, x0=WW_X0, horizon="10", requirements=["phi1", "phi2"])
    trace = os.path.join(work, "serve.csv")
    try:
        cmd = [STLC, "serve", WW_SPEC, "--model", predictor, "--mpc-config", WW_MPC,
               "--config", config(work, port, INSECURE, WW_CONFIG), "--periods", str(periods),
               "--trace", trace, "--insecure"]
        started = time.monotonic()
        run = subprocess.run(cmd, capture_output=True, text=True)
        took = time.monotonic() - started
    finally:
        plant.stop()
    expect(run.returncode == 0, f"stlc serve exited {run.returncode}: {run.stderr}{run.stdout}")
    served, server = rows(trace), rows(plant.trace)
    expect(len(served) == periods and len(server) == periods, f"{len(served)}, {len(server)} rows")
    expect(all(r["fault"] == "" and r["write"] == "ok" for r in served), "a fault in a clean run")
    # The client's trace has the predictor's measured states, not the output `y` the spec
    # reads; the server's has the plant's output: that is the trace the monitor judges.
    m = monitor_spec(WW_SPEC, plant.trace)
    expect(m.returncode == 0, f"stlc monitor on the server's trace: {m.returncode}\n{m.stdout}{m.stderr}")
    verdict = ", ".join(f"{name} {'satisfied' if ok == 'yes' else 'violated'} (robustness {rho})"
                        for name, ok, rho in (line.split()[:3] for line in m.stdout.splitlines()[1:]))
    for s, c in zip(server, served):
        for col in WW_STATES + ["u"]:
            expect(abs(float(s[col]) - float(c[col])) <= 1e-12, f"server and client differ in {col}")
    out = os.path.join(work, "reference")
    subprocess.run([STLC, "mpc", WW_SPEC, "--config", WW_MPC, "--predictor", predictor,
                    "--forecast", outside, "--duration", f"{60 * periods} s",
                    "--deadline", DEADLINE, "--no-plots", "--out", out],
                   check=True, capture_output=True, text=True)
    ref = rows(os.path.join(out, "signals.csv"))
    worst = 0.0
    for k in range(periods):
        for col, rcol in [(c, f"x:{c}") for c in WW_STATES] + [("y", "y:y"), ("u", "u")]:
            d = abs(float(server[k][col]) - float(ref[k][rcol]))
            worst = max(worst, d)
            expect(d <= TOLERANCE, f"sample {k}, `{col}`: served {server[k][col]}, stlc mpc {ref[k][rcol]}")
    statuses = sorted({r["status"] for r in served})
    late = sum(r["late"] == "1" for r in served)
    return (f"{periods} periods in {took:.1f} s, {late} late, statuses {statuses}; server trace: "
            f"{verdict}; largest difference from stlc mpc (x1..x6, y, u) {worst:.1e}")


def stopped(work, port, sig, code):
    """`stlc serve` without `--periods`, stopped by `sig` once a few cycles are in its trace:
    the exit code, every row complete, the safe input and the status `stopped` written after
    the last cycle (the server's trace has them), the session closed."""
    plant = Plant(work, port)
    trace = os.path.join(work, "serve.csv")
    cmd = [STLC, "serve", SPEC, "--model", MODEL, "--config", config(work, port, INSECURE),
           "--horizon", HORIZON, *COST, "--trace", trace, "--insecure"]
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if os.path.exists(trace) and len(rows(trace)) >= 5:
                break
            time.sleep(0.05)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
        # The server may be one write behind the client's exit: give it its last callback.
        time.sleep(0.3)
    finally:
        plant.stop()
    expect(proc.returncode == code, f"exit {proc.returncode}, expected {code}: {err}{out}")
    with open(trace) as f:
        text = f.read()
    expect(text.endswith("\n"), "the trace's last row is cut")
    served = rows(trace)
    header = text.splitlines()[0].split(",")
    expect(all(len(r) == len(header) and None not in r.values() for r in served), "a short row")
    expect(all(r["fault"] == "" and r["write"] == "ok" for r in served), "a fault before the stop")
    n = len(served)
    expect(f"after {n} cycles; safe input written" in out, out)
    server = rows(plant.trace)
    # One row per cycle, then the stop's write: the safe input (0 kW) and `stopped`.
    expect(len(server) == n + 1, f"{len(server)} server rows for {n} cycles")
    last = server[-1]
    expect(last["status"] == "stopped" and float(last["q1"]) == 0.0 and float(last["q2"]) == 0.0,
           f"{last}")
    name = sig.name
    return f"{name} after {n} cycles: exit {proc.returncode}, {n} complete rows, safe input and `stopped` on the plant"


def monitor_spec(spec, trace):
    return subprocess.run([STLC, "monitor", spec, "--trace", trace], capture_output=True, text=True)


def quantile(values, q):
    """Nearest rank, as `stlc serve` reports it."""
    v = sorted(values)
    return v[max(1, min(len(v), -(-int(q * len(v) * 1000) // 1000))) - 1]


def timing(work, port, periods):
    """A long clean run: the start lag behind the grid and the share of cycles that met
    their period, from the client's trace (no comparison: the forecast ends after 27 h)."""
    plant = Plant(work, port)
    try:
        run, trace, took = serve(work, config(work, port, INSECURE), periods, insecure=True)
    finally:
        plant.stop()
    served = rows(trace)
    expect(len(served) == periods, f"{len(served)} rows")
    lag = [float(r["lag_ms"]) for r in served]
    cycle = [float(r["cycle_ms"]) for r in served]
    plan = [float(r["plan_ms"]) for r in served]
    starts = [float(r["wall_s"]) for r in served]
    periods_ms = [(b - a) * 1e3 for a, b in zip(starts, starts[1:])]
    met = sum(r["late"] == "0" for r in served)
    faults = sum(r["fault"] != "" for r in served)
    return (
        f"{periods} periods in {took:.1f} s, {faults} faults; start lag p50 {quantile(lag, 0.5):.3f}"
        f" p99 {quantile(lag, 0.99):.3f} max {max(lag):.3f} ms; period p50 {quantile(periods_ms, 0.5):.3f}"
        f" p99 {quantile(periods_ms, 0.99):.3f} max {max(periods_ms):.3f} ms; plan p50 {quantile(plan, 0.5):.2f}"
        f" p99 {quantile(plan, 0.99):.2f} max {max(plan):.2f} ms; cycle p50 {quantile(cycle, 0.5):.2f}"
        f" p99 {quantile(cycle, 0.99):.2f} max {max(cycle):.2f} ms; {met} of {periods} met their period"
    )


CASES = {
    "clean20": lambda w, p: clean(w, p, 20),
    "secure20": lambda w, p: clean(w, p, 20, secure=True),
    "freeze": lambda w, p: faulty(w, p, 14, ["--freeze", "5:3"], freeze),
    "out_of_range": lambda w, p: faulty(w, p, 10, ["--out-of-range", "5:t1:99"], out_of_range),
    "bad_status": lambda w, p: faulty(w, p, 10, ["--bad-status", "5:t2"], bad_status),
    "refused": lambda w, p: faulty(w, p, 8, ["--refuse", "q1"], refused),
    "restart": lambda w, p: faulty(w, p, 80, ["--restart", "5:1"], restart),
    "wrong_certificate": lambda w, p: faulty(w, p, 5, [], wrong_certificate, secure=True, trust=False),
    "wrong_password": lambda w, p: faulty(w, p, 5, [], wrong_certificate, secure=True,
                                          password="not the password"),
    "warm_water20": lambda w, p: warm_water(w, p, 20),
    "sigint": lambda w, p: stopped(w, p, signal.SIGINT, 130),
    "sigterm": lambda w, p: stopped(w, p, signal.SIGTERM, 143),
    "day144": lambda w, p: clean(w, p, 144),
    "timing1000": lambda w, p: timing(w, p, 1000),
}

# The long runs (29 s and 200 s of periods) only on request.
DEFAULT = [c for c in CASES if c not in ("day144", "timing1000")]


def main():
    names = sys.argv[2:] or DEFAULT
    failed = 0
    started = time.monotonic()
    for i, name in enumerate(names):
        work = tempfile.mkdtemp(prefix=f"stlc-serve-{name}-")
        try:
            print(f"{name}: {CASES[name](work, 48400 + 7 * (os.getpid() % 100) + i)}", flush=True)
            shutil.rmtree(work)
        except Exception as e:  # report every case, then fail
            failed += 1
            print(f"{name}: FAILED: {e} (kept {work})", flush=True)
    print(f"{len(names) - failed} of {len(names)} passed in {time.monotonic() - started:.1f} s")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
