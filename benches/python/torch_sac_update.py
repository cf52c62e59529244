"""The same SAC update as gnrel's trainer, in PyTorch (CPU), for a side-by-side figure.

GN actor (the thesis architecture, sum aggregation, topology and observation map read from a
gnrel JSON dump) or MLP actor, twin MLP critics, batch 256; CleanRL's update (critic step,
actor step through both critics, temperature step, Polyak). Prints the median milliseconds per
update over interleaved rounds.

usage: torch_sac_update.py DUMP.json [--threads T] [--width W] [--rounds R] [--updates U]
"""
import argparse
import json
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

p = argparse.ArgumentParser()
p.add_argument("dump")
p.add_argument("--threads", type=int, default=1)
p.add_argument("--width", type=int, default=32)
p.add_argument("--rounds", type=int, default=5)
p.add_argument("--updates", type=int, default=20)
a = p.parse_args()
torch.set_num_threads(a.threads)
g = json.load(open(a.dump))["graph"]
E, N, EIN, NIN = g["edges"], g["nodes"], g["edge_in"], g["node_in"]
OBS, ACT = len(g["obs_slot"]), len(g["actions"])
slot = torch.tensor(g["obs_slot"])
send, recv = torch.tensor(g["senders"]), torch.tensor(g["receivers"])
inc = torch.zeros(N, E)
inc[recv, torch.arange(E)] = 1.0  # node i aggregates its incoming edges
out = torch.zeros(N, E)
out[send, torch.arange(E)] = 1.0


class ItemLinear(nn.Module):
    """Linear with one bias row per item (edge or node), as in gnrel's blob."""

    def __init__(self, i, o, items):
        super().__init__()
        self.lin = nn.Linear(i, o, bias=False)
        self.bias = nn.Parameter(torch.zeros(items, o).uniform_(-1 / i**0.5, 1 / i**0.5))

    def forward(self, x):
        return self.lin(x) + self.bias


class GnActor(nn.Module):
    def __init__(self, w):
        super().__init__()
        self.e1, self.v1, self.u1 = ItemLinear(EIN, w, E), ItemLinear(2 * w + NIN, w, N), nn.Linear(2 * w, w)
        self.e2, self.v2, self.u2 = ItemLinear(w, w, E), ItemLinear(3 * w, w, N), nn.Linear(3 * w, w)
        self.mean, self.log_std = nn.Linear(3 * w, ACT), nn.Linear(3 * w, ACT)

    def forward(self, obs):
        b = obs.shape[0]
        x = torch.zeros(b, E * EIN + N * NIN)
        x[:, slot] = obs
        xe, xv = x[:, : E * EIN].view(b, E, EIN), x[:, E * EIN :].view(b, N, NIN)
        e1 = F.relu(self.e1(xe))
        v1 = F.relu(self.v1(torch.cat([inc @ e1, out @ e1, xv], -1)))
        u1 = F.relu(self.u1(torch.cat([e1.sum(1), v1.sum(1)], -1)))
        e2 = F.relu(self.e2(e1))
        v2 = F.relu(self.v2(torch.cat([inc @ e2, out @ e2, v1], -1)))
        u2 = F.relu(self.u2(torch.cat([e2.sum(1), v2.sum(1), u1], -1)))
        h = torch.cat([e2.sum(1), v2.sum(1), u2], -1)
        return self.mean(h), self.log_std(h)


class MlpActor(nn.Module):
    def __init__(self, w):
        super().__init__()
        self.body = nn.Sequential(nn.Linear(OBS, w), nn.ReLU(), nn.Linear(w, w), nn.ReLU())
        self.mean, self.log_std = nn.Linear(w, ACT), nn.Linear(w, ACT)

    def forward(self, obs):
        h = self.body(obs)
        return self.mean(h), self.log_std(h)


def critic():
    return nn.Sequential(nn.Linear(OBS + ACT, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 1))


def sample(actor, obs):
    mu, raw = actor(obs)
    log_std = -5 + 3.5 * (torch.tanh(raw) + 1)
    std = log_std.exp()
    x = mu + std * torch.randn_like(mu)
    y = torch.tanh(x)
    logp = (-0.5 * ((x - mu) / std) ** 2 - log_std - 0.9189385).sum(1) - torch.log(1 - y**2 + 1e-6).sum(1)
    return y, logp


def make(kind):
    actor = GnActor(a.width) if kind == "gn" else MlpActor(256)
    qs = [critic(), critic()]
    qt = [critic(), critic()]
    for t, q in zip(qt, qs):
        t.load_state_dict(q.state_dict())
    log_alpha = torch.zeros(1, requires_grad=True)
    return dict(actor=actor, qs=qs, qt=qt, log_alpha=log_alpha,
                opt_q=torch.optim.Adam([p for q in qs for p in q.parameters()], lr=3e-4),
                opt_a=torch.optim.Adam(actor.parameters(), lr=3e-4), opt_al=torch.optim.Adam([log_alpha], lr=3e-4))


def update(m, batch):
    o, act, r, o2, d = batch
    alpha = m["log_alpha"].exp().detach()
    with torch.no_grad():
        a2, lp2 = sample(m["actor"], o2)
        x2 = torch.cat([o2, a2], 1)
        y = r + 0.99 * (1 - d) * (torch.min(m["qt"][0](x2), m["qt"][1](x2)).squeeze(1) - alpha * lp2)
    x = torch.cat([o, act], 1)
    loss_q = F.mse_loss(m["qs"][0](x).squeeze(1), y) + F.mse_loss(m["qs"][1](x).squeeze(1), y)
    m["opt_q"].zero_grad()
    loss_q.backward()
    m["opt_q"].step()
    pi, lp = sample(m["actor"], o)
    xp = torch.cat([o, pi], 1)
    loss_pi = (alpha * lp - torch.min(m["qs"][0](xp), m["qs"][1](xp)).squeeze(1)).mean()
    m["opt_a"].zero_grad()
    loss_pi.backward()
    m["opt_a"].step()
    loss_al = -(m["log_alpha"] * (lp.detach() - ACT)).mean()
    m["opt_al"].zero_grad()
    loss_al.backward()
    m["opt_al"].step()
    with torch.no_grad():
        for t, q in zip(m["qt"], m["qs"]):
            for pt, pq in zip(t.parameters(), q.parameters()):
                pt.mul_(0.995).add_(0.005 * pq)


torch.manual_seed(0)
B = 256
batch = (torch.randn(B, OBS), torch.rand(B, ACT) * 2 - 1, torch.randn(B), torch.randn(B, OBS), (torch.rand(B) < 0.05).float())
models = {"gn": make("gn"), "mlp": make("mlp")}
for m in models.values():
    for _ in range(3):
        update(m, batch)
times = {k: [] for k in models}
for _ in range(a.rounds):
    for k, m in models.items():
        t = time.perf_counter()
        for _ in range(a.updates):
            update(m, batch)
        times[k].append((time.perf_counter() - t) * 1e3 / a.updates)
print(f"PyTorch {torch.__version__}, {a.threads} thread(s), batch {B}: median ms/update over {a.rounds} rounds of {a.updates}")
for k, v in times.items():
    v.sort()
    name = f"GN actor w{a.width}, MLP critics 256x256" if k == "gn" else "MLP actor 256x256, MLP critics 256x256"
    print(f"  {name:<44} {v[len(v) // 2]:8.2f} ms  (min {v[0]:.2f})")
