#!/usr/bin/env python3
"""Writes tests/data/prototype_tgv.json: one right-hand side at t = 0 and the state after 10
steps of the numpy prototype ../shared/reference/tgv_ale_prototype.py (TGV, Δ = 0.05, h/Δ = 2,
c0 = 10, explicit Oger shifting, van Leer, SSP-RK3), for both Riemann dissipation forms.
Arrays are in asphodel's particle order (y-major lattice). Usage:
    python3 scripts/prototype_reference.py [path/to/shared/reference]
"""
import sys, os, json, datetime
ref = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "..", "shared", "reference")
sys.path.insert(0, ref)
import numpy as np
from tgv_ale_prototype import Sim

def reorder(a, n):
    # prototype index i*n + j (x-major) -> asphodel index j*n + i (y-major)
    a = np.asarray(a)
    return a.reshape((n, n) + a.shape[1:]).swapaxes(0, 1).reshape(a.shape)

out = {"meta": {"produced_by": "scripts/prototype_reference.py", "prototype": "shared/reference/tgv_ale_prototype.py",
                "date": datetime.date.today().isoformat(), "dx": 0.05, "h_over_dx": 2.0, "c0": 10.0,
                "shift": "explicit", "limiter": "vanleer", "steps": 10,
                "note": "the prototype's limited p* is the equal-impedance form of (S-6b'); asphodel uses the impedance-weighted form"}}
for diss in ["full", "zhang"]:
    s = Sim(0.05, "explicit", "vanleer", 10.0)
    s.diss = diss
    n = int(round(1.0 / 0.05))
    (v0, dom, dm, dq) = s.rhs(s.x, s.om, s.m, s.q)
    rec = {"rhs0": {"dvol": reorder(dom, n).tolist(), "dmass": reorder(dm, n).tolist(), "dmom": reorder(dq, n).tolist()}}
    t = 0.0
    dts = []
    for k in range(10):
        dt = s.step(t, 1.0); t += dt; dts.append(dt)
    rec["after10"] = {"t": t, "dt": dts, "x": reorder(s.x, n).tolist(), "vol": reorder(s.om, n).tolist(),
                      "mass": reorder(s.m, n).tolist(), "mom": reorder(s.q, n).tolist()}
    out[diss] = rec
json.dump(out, open(os.path.join(os.path.dirname(__file__), "..", "tests", "data", "prototype_tgv.json"), "w"))
print("ok")
