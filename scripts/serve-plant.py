"""A simulated plant behind an OPC UA server (asyncua), for `stlc serve`'s end-to-end tests.

The plant is either a linear model file (`--model`, schema `stlc.model`, e.g.
models/two_zones.toml), sampled by zero-order hold at its period, so that it is the plant
`stlc mpc --plant MODEL` simulates exactly; or one of stlc's simulated plants (`--plant`, a
preset such as `reconstructed`, the paper's warm-water plant, or a plant file), stepped by
the library itself through the Python package (`stlc.Plant.step`, the integrator `stlc mpc`
steps it with), one `--period` per cycle; its outputs are published and traced too.

Time is compressed in lockstep with the client: the plant advances one period each time the
client ends a cycle (its write of the `status` node, the last node of its write request;
another node with `--advance-on`), before the write is answered, so that the next read sees
the next sample whatever the wall clock does. Disturbances come from a CSV series (time in
seconds, then a column per disturbance), interpolated linearly between rows as `stlc` does;
each disturbance has a scalar node (the value now) and a `<name>_forecast` array node (the
next `--horizon` samples).

Nodes (namespace 2, string ids): every state, every disturbance and its forecast, every
input (writable doubles), `status` and `fault` (writable strings), `robustness` (writable
double), `v_<requirement>` (writable booleans, `--verdict NAME`, repeatable).

Faults for the tests: `--freeze K:N` (the state nodes keep their values from cycle K for N
cycles), `--out-of-range K:NAME:VALUE`, `--bad-status K:NAME`, `--refuse NAME` (the input
node is not writable), `--restart K:SECONDS` (the server stops at cycle K and comes back
after SECONDS with the plant as it was).

The server-side trace (`--trace`): one row per cycle, `t`, the states, outputs (`--plant`),
inputs and disturbances by name, and the client's status, in the format `stlc monitor` reads.
"""

import argparse
import asyncio
import csv
import math
import os
import sys
import tomllib

from asyncua import Server, ua
from asyncua.common.callback import CallbackType
from asyncua.server.user_managers import UserManager

NS_URI = "urn:stlc:serve-plant"


def matmul(a, b):
    return [[sum(x * y for x, y in zip(row, col)) for col in zip(*b)] for row in a]


def expm(m):
    """The matrix exponential by scaling and squaring a Taylor series (small, well-scaled
    matrices: a sampled thermal model)."""
    n = len(m)
    norm = max(sum(abs(v) for v in row) for row in m)
    squarings = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    scaled = [[v / 2**squarings for v in row] for row in m]
    result = [[float(i == j) for j in range(n)] for i in range(n)]
    term = [row[:] for row in result]
    for k in range(1, 30):
        term = [[v / k for v in row] for row in matmul(term, scaled)]
        result = [[a + b for a, b in zip(ra, rb)] for ra, rb in zip(result, term)]
    for _ in range(squarings):
        result = matmul(result, result)
    return result


class Model:
    """x+ = A x + B u + E w (sampled by zero-order hold when the file is continuous)."""

    def __init__(self, path):
        with open(path, "rb") as f:
            m = tomllib.load(f)
        self.states = [q["name"] for q in m["states"]]
        self.inputs = [q["name"] for q in m["inputs"]]
        self.disturbances = [q["name"] for q in m.get("disturbances", [])]
        self.period_s = float(m["period_s"])
        a, b = m["a"], m["b"]
        e = m.get("e", [[] for _ in self.states])
        nx, nu, nw = len(self.states), len(self.inputs), len(self.disturbances)
        if m.get("time", "discrete") == "continuous":
            size = nx + nu + nw
            aug = [[0.0] * size for _ in range(size)]
            for i in range(nx):
                row = list(a[i]) + list(b[i]) + list(e[i])
                for j, v in enumerate(row):
                    aug[i][j] = v * self.period_s
            phi = expm(aug)
            self.a = [row[:nx] for row in phi[:nx]]
            self.b = [row[nx : nx + nu] for row in phi[:nx]]
            self.e = [row[nx + nu :] for row in phi[:nx]]
        else:
            self.a, self.b, self.e = a, b, e

    def step(self, x, u, w):
        return [
            sum(ai * xi for ai, xi in zip(self.a[i], x))
            + sum(bi * ui for bi, ui in zip(self.b[i], u))
            + sum(ei * wi for ei, wi in zip(self.e[i], w))
            for i in range(len(x))
        ]


class LibraryPlant:
    """One of stlc's plants (a preset or a plant file), stepped by the library: `stlc mpc`'s
    plant, not a re-implementation of it."""

    def __init__(self, name, period_s):
        import stlc  # the Python package (scripts/serve-tests.sh builds it into the venv)

        self.plant = stlc.Plant.load(name)
        self.states = self.plant.states
        self.inputs = self.plant.inputs
        self.disturbances = self.plant.disturbances
        self.outputs = self.plant.outputs
        self.period_s = period_s

    def step(self, x, u, w):
        return [float(v) for v in self.plant.step(x, u, w, dt=self.period_s)]

    def outputs_of(self, x, u):
        return [float(v) for v in self.plant.outputs_of(x, u)]


class Series:
    """Disturbance values over time, linear between rows, the end rows held outside."""

    def __init__(self, path, names):
        with open(path) as f:
            rows = list(csv.reader(f))
        header = rows[0]
        cols = [header.index(n) for n in names]
        self.t = [float(r[0]) for r in rows[1:]]
        self.v = [[float(r[c]) for c in cols] for r in rows[1:]]

    def at(self, t):
        if t <= self.t[0]:
            return self.v[0]
        for i in range(1, len(self.t)):
            if t <= self.t[i]:
                t0, t1 = self.t[i - 1], self.t[i]
                if t == t1:
                    return self.v[i]
                s = (t - t0) / (t1 - t0)
                return [a + s * (b - a) for a, b in zip(self.v[i - 1], self.v[i])]
        return self.v[-1]


class Plant:
    def __init__(self, args):
        self.args = args
        if args.plant:
            if args.period is None:
                raise SystemExit("--plant needs --period (seconds): a plant has no period of its own")
            self.model = LibraryPlant(args.plant, args.period)
        else:
            self.model = Model(args.model)
            self.model.outputs = []
            self.model.outputs_of = lambda x, u: []
        self.series = Series(args.forecast, self.model.disturbances) if self.model.disturbances else None
        self.x = [float(v) for v in args.x0.split(",")]
        if len(self.x) == 1:
            self.x = self.x * len(self.model.states)
        self.u = [0.0] * len(self.model.inputs)
        self.k = 0
        self.nodes = {}
        self.trace = open(args.trace, "w", newline="") if args.trace else None
        if self.trace:
            cols = (["t"] + self.model.states + self.model.outputs + self.model.inputs
                    + self.model.disturbances + ["status", "wall_s"])
            self.trace.write(",".join(cols) + "\n")
            self.trace.flush()
        self.freeze = parse_window(args.freeze)
        self.loop_start = None

    def w(self, k):
        return self.series.at(k * self.model.period_s) if self.series else []

    async def build(self, server, idx):
        obj = await server.nodes.objects.add_object(idx, "plant")

        async def var(name, value, writable, vtype=None):
            node = await obj.add_variable(ua.NodeId(name, idx), name, value, varianttype=vtype)
            if writable:
                await node.set_writable()
            self.nodes[name] = node
            return node

        for name, v in zip(self.model.states, self.x):
            await var(name, v, False)
        for name, v in zip(self.model.outputs, self.model.outputs_of(self.x, self.u)):
            await var(name, v, False)
        w = self.w(0)
        for j, name in enumerate(self.model.disturbances):
            await var(name, w[j], False)
            await var(f"{name}_forecast", self.forecast(0, j), False, ua.VariantType.Double)
        for name in self.model.inputs:
            await var(name, 0.0, name not in self.args.refuse)
        await var("status", "", True, ua.VariantType.String)
        await var("fault", "", True, ua.VariantType.String)
        await var("robustness", 0.0, True)
        for name in self.args.verdict:
            await var(f"v_{name}", False, True)

    def forecast(self, k, j):
        return [self.w(k + i)[j] for i in range(self.args.horizon)]

    async def publish(self):
        k = self.k
        frozen = self.freeze and self.freeze[0] <= k < self.freeze[0] + self.freeze[1]
        if not frozen:
            for name, v in zip(self.model.states, self.x):
                await self.nodes[name].write_value(v)
            for name, v in zip(self.model.outputs, self.model.outputs_of(self.x, self.u)):
                await self.nodes[name].write_value(v)
        for spec in self.args.out_of_range:
            at, name, value = spec.split(":")
            if int(at) == k:
                await self.nodes[name].write_value(float(value))
        for spec in self.args.bad_status:
            at, name = spec.split(":")
            if int(at) == k:
                dv = ua.DataValue(ua.Variant(self.x[self.model.states.index(name)], ua.VariantType.Double),
                                  StatusCode=ua.StatusCode(ua.StatusCodes.BadSensorFailure))
                await self.nodes[name].write_value(dv)
        w = self.w(k)
        for j, name in enumerate(self.model.disturbances):
            await self.nodes[name].write_value(w[j])
            await self.nodes[f"{name}_forecast"].write_value(
                ua.Variant(self.forecast(k, j), ua.VariantType.Double))

    async def on_write(self, event, _dispatcher):
        written = {}
        for wv in event.request_params.NodesToWrite:
            value = wv.Value.Value.Value
            # A client may write a scalar as a one-element array (do-mpc's `set_value([v])`).
            if isinstance(value, list) and len(value) == 1:
                value = value[0]
            written[wv.NodeId.Identifier] = value
        # The inputs written (a refused one keeps its value), in this request or an earlier
        # one of the same cycle (a client that writes one node per request).
        for i, name in enumerate(self.model.inputs):
            if name in written and name not in self.args.refuse:
                self.u[i] = float(written[name])
        if self.args.advance_on not in written:
            return
        loop = asyncio.get_running_loop()
        if self.loop_start is None:
            self.loop_start = loop.time()
        w = self.w(self.k)
        if self.trace:
            y = self.model.outputs_of(self.x, self.u)
            row = [self.k * self.model.period_s] + self.x + y + self.u + w
            self.trace.write(",".join(repr(float(v)) for v in row)
                             + f",{written.get('status', '')},{loop.time() - self.loop_start:.6f}\n")
            self.trace.flush()
        self.x = self.model.step(self.x, self.u, w)
        self.k += 1
        await self.publish()


def parse_window(text, kind=int):
    if not text:
        return None
    k, n = text.split(":")
    return (int(k), kind(n))


async def serve_once(plant, args, stop_at):
    if args.secure:
        server = Server(user_manager=Users("operator", os.environ["STLC_TEST_PASSWORD"]))
    else:
        server = Server()
    await server.init()
    server.set_endpoint(f"opc.tcp://127.0.0.1:{args.port}/stlc/")
    server.set_server_name("stlc serve test plant")
    if args.secure:
        await server.load_certificate(os.path.join(args.secure, "server_cert.der"))
        await server.load_private_key(os.path.join(args.secure, "server_key.pem"))
        server.set_security_policy([ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt])
        server.set_identity_tokens([ua.UserNameIdentityToken])
    else:
        server.set_security_policy([ua.SecurityPolicyType.NoSecurity])
    idx = await server.register_namespace(NS_URI)
    if idx != 2:
        raise SystemExit(f"namespace index {idx}, expected 2")
    await plant.build(server, idx)
    await plant.publish()
    server.subscribe_server_callback(CallbackType.PostWrite, plant.on_write)
    async with server:
        print("ready", flush=True)
        while True:
            await asyncio.sleep(0.005)
            if stop_at is not None and plant.k >= stop_at:
                return


class Users(UserManager):
    def __init__(self, user, password):
        self.user, self.password = user, password

    def get_user(self, iserver, username=None, password=None, certificate=None):
        from asyncua.crypto.permission_rules import User, UserRole
        if username == self.user and password == self.password:
            return User(role=UserRole.User)
        return None


def make_certificate(directory):
    """A self-signed server certificate (DER) and key (PEM) for 127.0.0.1."""
    import datetime
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import rsa
    from cryptography.x509.oid import NameOID
    import ipaddress

    os.makedirs(directory, exist_ok=True)
    key = rsa.generate_private_key(public_exponent=65537, key_size=2048)
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "stlc test plant")])
    now = datetime.datetime.now(datetime.timezone.utc)
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(days=1))
        .not_valid_after(now + datetime.timedelta(days=30))
        .add_extension(x509.SubjectAlternativeName([
            x509.UniformResourceIdentifier("urn:freeopcua:python:server"),
            x509.DNSName("localhost"),
            x509.IPAddress(ipaddress.ip_address("127.0.0.1")),
        ]), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=True,
                                     key_encipherment=True, data_encipherment=True,
                                     key_agreement=False, key_cert_sign=True, crl_sign=False,
                                     encipher_only=False, decipher_only=False), critical=True)
        .add_extension(x509.ExtendedKeyUsage([x509.oid.ExtendedKeyUsageOID.SERVER_AUTH,
                                              x509.oid.ExtendedKeyUsageOID.CLIENT_AUTH]),
                       critical=False)
        .sign(key, hashes.SHA256())
    )
    with open(os.path.join(directory, "server_cert.der"), "wb") as f:
        f.write(cert.public_bytes(serialization.Encoding.DER))
    with open(os.path.join(directory, "server_key.pem"), "wb") as f:
        f.write(key.private_bytes(serialization.Encoding.PEM,
                                  serialization.PrivateFormat.TraditionalOpenSSL,
                                  serialization.NoEncryption()))


async def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--model", help="a linear model file (schema `stlc.model`)")
    source.add_argument("--plant", help="an stlc plant: a preset (`reconstructed`) or a plant file")
    p.add_argument("--period", type=float, help="seconds per cycle (with --plant)")
    p.add_argument("--advance-on", default="status",
                   help="the node whose write ends a cycle (default `status`, the last node of "
                        "`stlc serve`'s write; `q2` for a client that writes only its inputs)")
    p.add_argument("--forecast")
    p.add_argument("--x0", required=True)
    p.add_argument("--horizon", type=int, default=12)
    p.add_argument("--port", type=int, default=48400)
    p.add_argument("--trace")
    p.add_argument("--verdict", action="append", default=[])
    p.add_argument("--freeze")
    p.add_argument("--out-of-range", action="append", default=[])
    p.add_argument("--bad-status", action="append", default=[])
    p.add_argument("--refuse", action="append", default=[])
    p.add_argument("--restart")
    p.add_argument("--secure", help="a directory for the server's certificate and key")
    p.add_argument("--make-certificate", help="write a server certificate and key here, then exit")
    args = p.parse_args()
    if args.make_certificate:
        make_certificate(args.make_certificate)
        return
    plant = Plant(args)
    restart = parse_window(args.restart, float) if args.restart else None
    if restart:
        await serve_once(plant, args, restart[0])
        print(f"stopped at cycle {plant.k}", file=sys.stderr, flush=True)
        await asyncio.sleep(restart[1])
    await serve_once(plant, args, None)


if __name__ == "__main__":
    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
