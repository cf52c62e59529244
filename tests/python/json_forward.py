"""The GN forward pass written from the JSON dump alone (docs/policy-json.md), in numpy.

Reads {"dump": PATH, "obs": [[...], ...]} on stdin; prints {"mu": [...], "action": [...]}.
Used by tests/tests/suite/train_cli.rs to show that the dump is complete and readable as documented.
"""
import json
import sys

import numpy as np

req = json.load(sys.stdin)
with open(req["dump"]) as f:
    d = json.load(f)
g = d["graph"]
L = {l["name"]: (np.array(l["weight"], dtype=np.float64).reshape(l["rows"], l["cols"]),
                 np.array(l["bias"], dtype=np.float64).reshape(l["bias_rows"], l["cols"])) for l in d["layers"]}
ne, nn, ein, nin = g["edges"], g["nodes"], g["edge_in"], g["node_in"]
send, recv = np.array(g["senders"]), np.array(g["receivers"])
agg = {"sum": lambda x: x.sum(0) if len(x) else np.zeros(x.shape[1]),
       "mean": lambda x: x.mean(0) if len(x) else np.zeros(x.shape[1]),
       "max": lambda x: np.maximum(x.max(0), 0) if len(x) else np.zeros(x.shape[1])}[d["aggregation"]]
relu = lambda x: np.maximum(x, 0)


def lin(name, x):
    w, b = L[name]
    return x @ w + b  # one bias row per item (edges, nodes) or a single row


def forward(obs):
    slots = np.zeros(ne * ein + nn * nin)
    slots[np.array(g["obs_slot"])] = obs
    xe, xv = slots[:ne * ein].reshape(ne, ein), slots[ne * ein:].reshape(nn, nin)

    def block(le, ln, lg, ein_, vin, u):
        e = relu(lin(le, ein_))
        inc = np.stack([agg(e[recv == i]) for i in range(nn)])
        out = np.stack([agg(e[send == i]) for i in range(nn)])
        v = relu(lin(ln, np.concatenate([inc, out, vin], 1)))
        gu = np.concatenate([agg(e), agg(v)] + ([u] if u is not None else []))
        return e, v, relu(lin(lg, gu[None, :])[0])

    e1, v1, u1 = block("edge1", "node1", "global1", xe, xv, None)
    e2, v2, u2 = block("edge2", "node2", "global2", e1, v1, u1)
    h = np.concatenate([agg(e2), agg(v2), u2])[None, :]
    mu = lin("mean", h)[0]
    lo = np.array([a["ctrl"][0] for a in g["actions"]])
    hi = np.array([a["ctrl"][1] for a in g["actions"]])
    return mu, (lo + hi) / 2 + (hi - lo) / 2 * np.tanh(mu)


res = [forward(np.array(o, dtype=np.float64)) for o in req["obs"]]
json.dump({"mu": [r[0].tolist() for r in res], "action": [r[1].tolist() for r in res]}, sys.stdout)
