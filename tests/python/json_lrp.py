"""ε-LRP of the GN policy written from the JSON dump alone (docs/policy-json.md), in numpy
float64, independent of the runtime's and of the reference model's code.

Reads {"dump": PATH, "obs": [[...], ...], "epsilon": E, "mu": [[...], ...] (optional)} on
stdin; prints {"mu": [...], "relevance": [[[...]]], "absorbed": [[...]]} (per step: μ, the
matrix R[action][component], the relevance not reaching an input per action).

"mu", when given, replaces the float64 μ as each action's seed *and* in the mean head's
denominator: what the runtime computes when its float32 forward pass lands on another μ. That
is how tests/tests/suite/train_cli.rs separates the forward pass's rounding (which only μ carries to
the relevance in an ill-conditioned step) from how the relevance is propagated.

The rule: seed μ_a for action a; every linear layer hands input i the share
x_i w_ij / (z_j + ε·sign z_j) · R_j (sign 0 = +1, the bias keeps the rest); ReLU passes
relevance; a sum or mean aggregation gives each member its share m_k / Σm of the aggregate's
relevance; max gives it to the first member attaining the maximum.
"""
import json
import sys

import numpy as np

req = json.load(sys.stdin)
with open(req["dump"]) as f:
    d = json.load(f)
g = d["graph"]
EPS = float(req["epsilon"])
L = {l["name"]: (np.array(l["weight"], dtype=np.float64).reshape(l["rows"], l["cols"]),
                 np.array(l["bias"], dtype=np.float64).reshape(l["bias_rows"], l["cols"])) for l in d["layers"]}
ne, nn, ein, nin, w = g["edges"], g["nodes"], g["edge_in"], g["node_in"], d["width"]
send, recv = np.array(g["senders"]), np.array(g["receivers"])
kind = d["aggregation"]
inc1 = [np.nonzero(recv == i)[0] for i in range(nn)]
out1 = [np.nonzero(send == i)[0] for i in range(nn)]
ncomp = len(g["components"])


def agg(x):
    if len(x) == 0:
        return np.zeros(w)
    return {"sum": x.sum(0), "mean": x.mean(0), "max": np.maximum(x.max(0), 0)}[kind]


def agg_back(members, rel):
    """Relevance of each member row of an aggregation of `members` whose output has relevance
    `rel`."""
    value = agg(members)
    out = np.zeros_like(members)
    for j in range(w):
        if rel[j] == 0 or value[j] == 0:
            continue
        if kind == "max":
            hit = np.nonzero(members[:, j] == value[j])[0]
            if len(hit):
                out[hit[0], j] = rel[j]
        else:
            out[:, j] = members[:, j] / members[:, j].sum() * rel[j]
    return out


class Lin:
    """One linear layer applied to item `item`, remembering its input and pre-activation."""

    def __init__(self, name, x, item=0):
        wt, b = L[name]
        self.w, self.x = wt, x
        self.z = x @ wt + b[item if b.shape[0] > 1 else 0]

    def back(self, r, absorbed):
        den = self.z + EPS * np.where(self.z < 0, -1.0, 1.0)
        s = np.where(r != 0, r / den, 0.0)
        given = self.x * (self.w @ s)
        absorbed[0] += r.sum() - given.sum()
        return given


def nodes_back(layers, rv, e, re, absorbed):
    """Every node layer's relevance `rv` handed back: its incoming and outgoing edge aggregates'
    shares added into `re` (the edges' relevance), its own input's returned."""
    own = []
    for i in range(nn):
        rn = layers[i].back(rv[i], absorbed)
        re[inc1[i]] += agg_back(e[inc1[i]], rn[:w])
        re[out1[i]] += agg_back(e[out1[i]], rn[w:2 * w])
        own.append(rn[2 * w:])
    return np.stack(own)


def relu(x):
    return np.maximum(x, 0)


def lrp(obs, mu_seed):
    slots = np.zeros(ne * ein + nn * nin)
    slots[np.array(g["obs_slot"])] = obs
    xe, xv = slots[:ne * ein].reshape(ne, ein), slots[ne * ein:].reshape(nn, nin)
    # Forward, keeping every layer.
    le1 = [Lin("edge1", xe[k], k) for k in range(ne)]
    e1 = np.stack([relu(l.z) for l in le1])
    ln1 = [Lin("node1", np.concatenate([agg(e1[inc1[i]]), agg(e1[out1[i]]), xv[i]]), i) for i in range(nn)]
    v1 = np.stack([relu(l.z) for l in ln1])
    lg1 = Lin("global1", np.concatenate([agg(e1), agg(v1)]))
    u1 = relu(lg1.z)
    le2 = [Lin("edge2", e1[k], k) for k in range(ne)]
    e2 = np.stack([relu(l.z) for l in le2])
    ln2 = [Lin("node2", np.concatenate([agg(e2[inc1[i]]), agg(e2[out1[i]]), v1[i]]), i) for i in range(nn)]
    v2 = np.stack([relu(l.z) for l in ln2])
    lg2 = Lin("global2", np.concatenate([agg(e2), agg(v2), u1]))
    u2 = relu(lg2.z)
    head = Lin("mean", np.concatenate([agg(e2), agg(v2), u2]))
    mu = head.z.copy()
    if mu_seed is not None:
        head.z = np.array(mu_seed, dtype=np.float64)
    nact = len(mu)
    R = np.zeros((nact, ncomp))
    absorbed = np.zeros(nact)
    for a in range(nact):
        ab = [0.0]
        seed = np.zeros(nact)
        seed[a] = head.z[a]
        rh = head.back(seed, ab)
        re2, rv2 = agg_back(e2, rh[:w]), agg_back(v2, rh[w:2 * w])
        rg2 = lg2.back(rh[2 * w:], ab)
        re2 += agg_back(e2, rg2[:w])
        rv2 += agg_back(v2, rg2[w:2 * w])
        ru1 = rg2[2 * w:]
        rv1 = nodes_back(ln2, rv2, e2, re2, ab)
        re1 = np.stack([le2[k].back(re2[k], ab) for k in range(ne)])
        rg1 = lg1.back(ru1, ab)
        re1 += agg_back(e1, rg1[:w])
        rv1 += agg_back(v1, rg1[w:])
        rxv = nodes_back(ln1, rv1, e1, re1, ab)
        rxe = np.stack([le1[k].back(re1[k], ab) for k in range(ne)])
        rslots = np.concatenate([rxe.ravel(), rxv.ravel()])
        for i, s in enumerate(g["obs_slot"]):
            R[a, g["obs_component"][i]] += rslots[s]
        absorbed[a] = ab[0]
    return mu, R, absorbed


seeds = req.get("mu") or [None] * len(req["obs"])
res = [lrp(np.array(o, dtype=np.float64), m) for o, m in zip(req["obs"], seeds)]
json.dump({"mu": [r[0].tolist() for r in res], "relevance": [r[1].tolist() for r in res],
           "absorbed": [r[2].tolist() for r in res]}, sys.stdout)
