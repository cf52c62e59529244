"""The Python peers' side of benches/compare.sh: the same policy in PyTorch (eager, one thread),
Zennit and ONNX Runtime, built from gnrel's open JSON dump (docs/policy-json.md), checked against
the runtime's own outputs, then timed.

* PyTorch eager `act` (batch 1, inference mode) and gradient × input of every action (the
  observation repeated once per action, one backward pass for the batch).
* Zennit's ε-LRP of every action, batched the same way, on a module-per-item copy of the network
  so that every affine map (with its own bias row) is one `nn.Linear` for Zennit's rule, at the
  blob's ε; the sum aggregations are fixed 0/1 `nn.Linear` maps under ε = 1e-9, i.e. the
  proportional split gnrel's runtime makes. Checked against the runtime's relevance of every
  action to every observation element.
* ONNX Runtime `act` (batch 1, one thread) of the network exported by torch.onnx.

Benchmark-only: torch, zennit, onnx and onnxruntime come from a venv outside the project's set-up.

usage: peers.py DUMP.json CHECK.json ROUNDS CALLS
prints one JSON line per row: {"row", "us": [per-call µs of each round], "rss_kb"}, and one
"check" line: the largest deviations from the runtime's actions and relevance.
"""
import json
import resource
import sys
import time

import torch
import torch.nn as nn

torch.set_num_threads(1)
dump, check_file, ROUNDS, CALLS = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
d = json.load(open(dump))
check = json.load(open(check_file))
if d["aggregation"] != "sum":
    sys.exit(f"peers.py implements sum aggregation only, the policy has {d['aggregation']}")
g = d["graph"]
E, N, EIN, NIN, W = g["edges"], g["nodes"], g["edge_in"], g["node_in"], d["width"]
OBS, A = len(g["obs_slot"]), len(g["actions"])
L = {l["name"]: (torch.tensor(l["weight"], dtype=torch.float32), torch.tensor(l["bias"], dtype=torch.float32)) for l in d["layers"]}
lo = torch.tensor([a["ctrl"][0] for a in g["actions"]], dtype=torch.float32)
hi = torch.tensor([a["ctrl"][1] for a in g["actions"]], dtype=torch.float32)
centre, half = (lo + hi) / 2, (hi - lo) / 2
# Observation -> input slots (a 0/1 map: each element feeds one slot).
scatter = torch.zeros(OBS, E * EIN + N * NIN)
scatter[torch.arange(OBS), torch.tensor(g["obs_slot"])] = 1.0
inc_in, inc_out = torch.zeros(N, E), torch.zeros(N, E)
inc_in[torch.tensor(g["receivers"]), torch.arange(E)] = 1.0
inc_out[torch.tensor(g["senders"]), torch.arange(E)] = 1.0


class GnFast(nn.Module):
    """The network in batched tensor operations (per-item biases as tensors): the fast form."""

    def __init__(self):
        super().__init__()
        for k, (w, b) in L.items():
            self.register_buffer(f"{k}_w", w)
            self.register_buffer(f"{k}_b", b)
        self.register_buffer("scatter", scatter)
        self.register_buffer("inc_in", inc_in)
        self.register_buffer("inc_out", inc_out)

    def forward(self, obs):
        b = obs.shape[0]
        x = obs @ self.scatter
        xe = x[:, : E * EIN].reshape(b, E, EIN)
        # Node features, if the graph has any (HalfCheetah's and Walker2d's are all on edges).
        xv = [x[:, E * EIN :].reshape(b, N, NIN)] if NIN else []
        e1 = torch.relu(xe @ self.edge1_w + self.edge1_b)
        v1 = torch.relu(torch.cat([self.inc_in @ e1, self.inc_out @ e1, *xv], -1) @ self.node1_w + self.node1_b)
        u1 = torch.relu(torch.cat([e1.sum(1), v1.sum(1)], -1) @ self.global1_w + self.global1_b[0])
        e2 = torch.relu(e1 @ self.edge2_w + self.edge2_b)
        v2 = torch.relu(torch.cat([self.inc_in @ e2, self.inc_out @ e2, v1], -1) @ self.node2_w + self.node2_b)
        u2 = torch.relu(torch.cat([e2.sum(1), v2.sum(1), u1], -1) @ self.global2_w + self.global2_b[0])
        return torch.cat([e2.sum(1), v2.sum(1), u2], -1) @ self.mean_w + self.mean_b[0]


def linear(name, item=0, rows=None):
    w, b = L[name]
    m = nn.Linear(w.shape[0], w.shape[1])
    m.weight.data, m.bias.data = w.T.contiguous(), b[item].clone()
    return m


def fixed(matrix):
    """A fixed 0/1 aggregation as a bias-free Linear over the item axis."""
    m = nn.Linear(matrix.shape[1], matrix.shape[0], bias=False)
    m.weight.data = matrix.clone()
    return m


class GnModules(nn.Module):
    """The same network with one nn.Linear per item (edge, node) and per aggregation, for Zennit."""

    def __init__(self):
        super().__init__()
        self.edge1 = nn.ModuleList(linear("edge1", k) for k in range(E))
        self.node1 = nn.ModuleList(linear("node1", i) for i in range(N))
        self.edge2 = nn.ModuleList(linear("edge2", k) for k in range(E))
        self.node2 = nn.ModuleList(linear("node2", i) for i in range(N))
        self.global1, self.global2, self.mean = linear("global1"), linear("global2"), linear("mean")
        # One module per use: Zennit's hooks keep a module's last forward input, so a module
        # called twice in one pass would be explained with the wrong input.
        self.agg = nn.ModuleList(
            nn.ModuleList([fixed(inc_in), fixed(inc_out), fixed(torch.ones(1, E)), fixed(torch.ones(1, N))]) for _ in range(2)
        )
        self.relu = nn.ReLU()
        self.register_buffer("scatter", scatter)

    def over_items(self, agg, x):  # (b, items, w) -> (b, out, w)
        return agg(x.transpose(1, 2)).transpose(1, 2)

    def forward(self, obs):
        b = obs.shape[0]
        x = obs @ self.scatter
        xe = x[:, : E * EIN].reshape(b, E, EIN)
        xv = x[:, E * EIN :].reshape(b, N, NIN) if NIN else None
        (in1, out1, all_e1, all_v1), (in2, out2, all_e2, all_v2) = self.agg
        e1 = torch.stack([self.relu(self.edge1[k](xe[:, k])) for k in range(E)], 1)
        ai, ao = self.over_items(in1, e1), self.over_items(out1, e1)
        node_in = lambda i: [ai[:, i], ao[:, i]] + ([xv[:, i]] if NIN else [])  # noqa: E731
        v1 = torch.stack([self.relu(self.node1[i](torch.cat(node_in(i), -1))) for i in range(N)], 1)
        u1 = self.relu(self.global1(torch.cat([self.over_items(all_e1, e1)[:, 0], self.over_items(all_v1, v1)[:, 0]], -1)))
        e2 = torch.stack([self.relu(self.edge2[k](e1[:, k])) for k in range(E)], 1)
        ai, ao = self.over_items(in2, e2), self.over_items(out2, e2)
        v2 = torch.stack([self.relu(self.node2[i](torch.cat([ai[:, i], ao[:, i], v1[:, i]], -1))) for i in range(N)], 1)
        se, sv = self.over_items(all_e2, e2)[:, 0], self.over_items(all_v2, v2)[:, 0]
        u2 = self.relu(self.global2(torch.cat([se, sv, u1], -1)))
        return self.mean(torch.cat([se, sv, u2], -1))


fast, modules = GnFast().eval(), GnModules().eval()
obs = torch.tensor([s["obs"] for s in check["steps"]], dtype=torch.float32)
steps = obs.shape[0]
want_mu = torch.tensor([s["mu"] for s in check["steps"]])
want_act = torch.tensor([s["action"] for s in check["steps"]])
want_rel = torch.tensor([s["relevance"] for s in check["steps"]])  # (steps, A, OBS)
with torch.inference_mode():
    mu_fast, mu_mod = fast(obs), modules(obs)
act_err = (centre + half * torch.tanh(mu_fast) - want_act).abs().max().item()
mu_err = max((mu_fast - want_mu).abs().max().item(), (mu_mod - want_mu).abs().max().item())

# Zennit's ε-LRP: the blob's ε on every layer of the network, ~0 on the fixed aggregations.
from zennit.attribution import Gradient  # noqa: E402
from zennit.core import Composite  # noqa: E402
from zennit.rules import Epsilon  # noqa: E402

aggs = {id(m) for block in modules.agg for m in block}


def rule_of(ctx, name, module):
    if isinstance(module, nn.Linear):
        return Epsilon(epsilon=1e-9) if id(module) in aggs else Epsilon(epsilon=check["epsilon"])
    return None


composite = Composite(module_map=rule_of)
eye = torch.eye(A)


def zennit_lrp(o):
    x = o.expand(A, -1).clone().requires_grad_(True)
    with Gradient(modules, composite) as attributor:
        _, rel = attributor(x, lambda out: eye * out)
    return rel


rel = torch.stack([zennit_lrp(obs[t : t + 1]) for t in range(steps)])
rel_err = ((rel - want_rel).abs().max() / want_rel.abs().max()).item()

# ONNX Runtime.
import io  # noqa: E402

import onnxruntime as ort  # noqa: E402

buf = io.BytesIO()
torch.onnx.export(fast, (obs[:1],), buf, input_names=["obs"], output_names=["mu"], dynamo=False)
opts = ort.SessionOptions()
opts.intra_op_num_threads, opts.inter_op_num_threads = 1, 1
sess = ort.InferenceSession(buf.getvalue(), opts, providers=["CPUExecutionProvider"])
np_obs = obs.numpy()
ort_err = abs(sess.run(None, {"obs": np_obs[:1]})[0] - want_mu[:1].numpy()).max()
print(json.dumps({"check": True, "action_max_abs_err": act_err, "mu_max_abs_err": max(mu_err, float(ort_err)),
                  "zennit_relevance_max_err_over_max_abs": rel_err}), flush=True)


def act_torch(i):
    with torch.inference_mode():
        mu = fast(obs[i : i + 1])
        return centre + half * torch.tanh(mu)


def grad_x_input(i):
    x = obs[i : i + 1].expand(A, -1).clone().requires_grad_(True)
    mu = fast(x)
    (mu * eye).sum().backward()
    return x.grad * x


def act_ort(i):
    return sess.run(None, {"obs": np_obs[i : i + 1]})[0]


rows = [
    ("PyTorch eager act (1 thread)", act_torch),
    ("PyTorch gradient × input, all actions (batched)", grad_x_input),
    ("Zennit ε-LRP, all actions (batched)", lambda i: zennit_lrp(obs[i : i + 1])),
    ("ONNX Runtime act (1 thread)", act_ort),
]
times = {name: [] for name, _ in rows}
for _ in range(ROUNDS):
    for name, f in rows:
        calls = max(1, CALLS // 20) if name.startswith("Zennit") else CALLS
        t = time.perf_counter()
        for k in range(calls):
            f(k % steps)
        times[name].append((time.perf_counter() - t) * 1e6 / calls)
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
for name, _ in rows:
    print(json.dumps({"row": name, "us": times[name], "rss_kb": rss}))
