#!/usr/bin/env python3
"""Cross-checks `stlc.Mpc` with a rate term against do-mpc (issue 26): the same linear MPC
without STL constraints (x+ = 0.9 x + 0.5 u, cost sum Q (x - ref)^2 + R u^2 over the horizon,
do-mpc's `rterm` S (u_k - u_{k-1})^2, 0 <= u <= 5) in a closed loop on the model itself, with a
kick of the plant at one sample so that the input moves. Prints the largest difference of the
applied inputs and exits 1 when it is above 1e-6.

stlc's first step has no move term (no input was applied before it); do-mpc's compares with
its `u0`. So stlc plans step 0, and both loops go on from its state and input: do-mpc's step j
is stlc's step j + 1.

Measured (do-mpc 5.1.2, casadi 3.8.2, IPOPT tol 1e-12; 14 steps): rate weight 20: 4.4e-9 kW,
2: 1.3e-7 kW, 200: 4.9e-8 kW. Without a rate term (0) the kick drives the input to its bound
5 kW at one step, where branch and bound's interior-point QP (Clarabel) stops 1e-6 inside the
bound (4.999999): 4.3e-6 kW, above the tolerance.

Two interpreters: the default mode runs stlc (the venv of scripts/python-tests.sh) and calls
`--dompc-python` (a venv with do-mpc; scripts/dompc-crosscheck.sh makes one) in `--dompc` mode
for do-mpc's inputs.

    scripts/dompc-crosscheck.sh [--steps 15] [--rate 20]
"""

import argparse
import json
import subprocess
import sys

A, B, Q, R, REF, NP, X0, KICK_AT, KICK = 0.9, 0.5, 1.0, 0.1, 21.0, 6, 20.0, 6, 1.0
TOLERANCE = 1e-6


def plant(x, u, k):
    """The plant: the model, and a loss of KICK degC at sample KICK_AT."""
    return A * x + B * u - (KICK if k == KICK_AT else 0.0)


def dompc_inputs(x1, u0, steps, rate):
    """do-mpc's applied inputs from state x1 (sample 1) with previous input u0."""
    import numpy as np
    import do_mpc

    model = do_mpc.model.Model("discrete")
    t = model.set_variable("_x", "t")
    q = model.set_variable("_u", "q")
    model.set_rhs("t", A * t + B * q)
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = NP
    mpc.settings.t_step = 60.0
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes",
                                "ipopt.tol": 1e-12}
    # lterm at x_0 .. x_{N-1} plus mterm at x_N is stlc's sum over x_1 .. x_N, up to the
    # constant Q (x_0 - ref)^2.
    mpc.set_objective(lterm=Q * (t - REF) ** 2 + R * q ** 2, mterm=Q * (t - REF) ** 2)
    mpc.set_rterm(q=rate)
    mpc.bounds["lower", "_u", "q"] = 0.0
    mpc.bounds["upper", "_u", "q"] = 5.0
    mpc.setup()
    mpc.x0 = np.array([[x1]])
    mpc.u0 = np.array([[u0]])
    mpc.set_initial_guess()
    x, out = x1, []
    for k in range(1, steps):
        u = float(mpc.make_step(np.array([[x]]))[0, 0])
        out.append(u)
        x = plant(x, u, k)
    return out


def stlc_inputs(steps, rate):
    import stlc

    spec = stlc.Spec.parse("period 60 s;\ninput q : kW in [0, 5];\noutput t : degC in [0, 40];\n"
                           "spec cap = q <= 5 kW;\n")
    model = stlc.LinearModel([[A]], [[B]], period=60.0, states=[("t", "degC")],
                             inputs=[("q", "kW")])
    mpc = stlc.Mpc(spec, model, horizon=NP, cost={
        "outputs": {"t": (Q, REF)}, "inputs": {"q": R}, "rates": {"q": rate},
        "tolerance": 1e-10})
    x, states, out = X0, [], []
    for k in range(steps):
        states.append(x)
        u = float(mpc.plan(k, [x]).inputs[0])
        out.append(u)
        x = plant(x, u, k)
    return states, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=15)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--dompc", action="store_true", help="do-mpc side: print its inputs")
    ap.add_argument("--x1", type=float)
    ap.add_argument("--u0", type=float)
    ap.add_argument("--dompc-python", default=sys.executable)
    args = ap.parse_args()
    if args.dompc:
        print(json.dumps(dompc_inputs(args.x1, args.u0, args.steps, args.rate)))
        return 0
    states, ours = stlc_inputs(args.steps, args.rate)
    p = subprocess.run([args.dompc_python, __file__, "--dompc", "--steps", str(args.steps),
                        "--rate", repr(args.rate), "--x1", repr(states[1]), "--u0", repr(ours[0])],
                       capture_output=True, text=True, check=True)
    theirs = json.loads(p.stdout.strip().splitlines()[-1])
    diff = max(abs(a - b) for a, b in zip(ours[1:], theirs))
    import importlib.metadata as md
    print(f"stlc {md.version('stlc')} against do-mpc (rate weight {args.rate}, "
          f"{len(theirs)} closed-loop steps): largest input difference {diff:.2e} kW")
    print("stlc  ", " ".join(f"{u:.6f}" for u in ours[1:]))
    print("do-mpc", " ".join(f"{u:.6f}" for u in theirs))
    return 0 if diff <= TOLERANCE else 1


if __name__ == "__main__":
    sys.exit(main())
