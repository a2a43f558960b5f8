#!/usr/bin/env python3
"""What the IIPS system of a periodic snapshot looks like (issue 19): builds S and b = −ω∘∇C of
method.md §8.3 from a Taylor–Green snapshot (all particles unknowns, volumes as written), and prints

* the spectral weight of b: the share of ‖b‖² in eigenmodes of S with |λ| below a fraction of
  λ_max, from the Gauss quadrature of a fully reorthogonalised Lanczos run started at b;
* MINRES from zero on S y = b: the true relative residual, the largest h·|∇C_i + δ(∇C_i)| of the
  linearised update and the largest |y_i|/Δ after 1 … 1000 iterations;
* the split of h·∇C into a part smooth over 16Δ cells and the rest;
* where the largest h|∇C_i| sit: their nearest-neighbour distance and volume.

    pip install numpy scipy h5py
    scripts/iips_spectrum.py RUN/snapshots/snap_000002.h5 [LANCZOS_STEPS]

It is an analysis aid written against the method, independent of the solver's code (a second
opinion on S), and slow: ≈ 1 min at 25 600 particles.
"""
import math
import sys

import h5py
import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree


def system(path):
    with h5py.File(path) as f:
        x = f["position"][:] % 1.0
        w = f["volume"][:]
        h, dx, t = float(f.attrs["h"]), float(f.attrs["dx"]), float(f.attrs["time"])
    n = len(x)
    pairs = cKDTree(x, boxsize=1.0).query_pairs(2 * h, output_type="ndarray")
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    d = x[i] - x[j]
    d -= np.round(d)
    r = np.linalg.norm(d, axis=1)
    q = r / h
    a = 7.0 / (4.0 * math.pi * h * h)  # Wendland C2, 2-D
    grad = (-5.0 * a * (1 - q / 2) ** 3 / h**2)[:, None] * d
    g = np.zeros((n, 2))
    np.add.at(g, i, w[j, None] * grad)
    c1 = 5.0 * a / h**2 * (1 - q / 2) ** 2
    hess = c1[:, None, None] * (np.einsum("pa,pb->pab", d, d) * (1.5 / (h * r))[:, None, None]
                                - (1 - q / 2)[:, None, None] * np.eye(2))
    rows, cols, vals = [], [], []
    for p in range(2):
        for s in range(2):
            v = w[i] * w[j] * hess[:, p, s]
            rows += [2 * i + p, 2 * i + p]
            cols += [2 * j + s, 2 * i + s]
            vals += [-v, v]
    S = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(2 * n, 2 * n)).tocsr()
    return x, w, g, h, dx, t, S


def spectral_weight(S, b, k):
    V = np.zeros((k + 1, len(b)))
    al, be = np.zeros(k), np.zeros(k + 1)
    V[0] = b / np.linalg.norm(b)
    for m in range(k):
        v = S @ V[m] - (be[m] * V[m - 1] if m else 0.0)
        al[m] = v @ V[m]
        v -= al[m] * V[m]
        for _ in range(2):  # full reorthogonalisation, twice (classical Gram–Schmidt is not enough once)
            v -= V[: m + 1].T @ (V[: m + 1] @ v)
        be[m + 1] = np.linalg.norm(v)
        if not be[m + 1] > 1e-12 * abs(al[: m + 1]).max():  # an invariant subspace: stop there
            k = m + 1
            al, be = al[:k], be[: k + 1]
            break
        V[m + 1] = v / be[m + 1]
    theta, U = np.linalg.eigh(np.diag(al) + np.diag(be[1:k], 1) + np.diag(be[1:k], -1))
    return theta, U[0] ** 2


def minres_history(S, b, w, h, dx, report):
    n2 = len(b)
    y, vp, wp, wp2 = np.zeros(n2), np.zeros(n2), np.zeros(n2), np.zeros(n2)
    beta1 = np.linalg.norm(b)
    v, beta, eta = b / beta1, beta1, beta1
    gp, gc, sp_, sc = 1.0, 1.0, 0.0, 0.0
    for it in range(1, max(report) + 1):
        p = S @ v
        alpha = v @ p
        p -= alpha * v + beta * vp
        bn = np.linalg.norm(p)
        delta = gc * alpha - gp * sc * beta
        r1 = math.hypot(delta, bn)
        r2, r3 = sc * alpha + gp * gc * beta, sp_ * beta
        gn, sn = delta / r1, bn / r1
        wk = (v - r3 * wp2 - r2 * wp) / r1
        y += gn * eta * wk
        wp2, wp = wp, wk
        eta *= -sn
        vp, v, beta = v, p / bn, bn
        gp, gc, sp_, sc = gc, gn, sc, sn
        if it in report:
            res = b - S @ y
            lin = np.linalg.norm(res.reshape(-1, 2) / w[:, None], axis=1)
            print(f"  MINRES {it:5d} it: residual {np.linalg.norm(res) / beta1:.3f}, "
                  f"h·L∞ of the linearised ∇C {h * lin.max():.2e}, max|y|/Δ {np.linalg.norm(y.reshape(-1, 2), axis=1).max() / dx:.3f}")


def main():
    path = sys.argv[1]
    k = int(sys.argv[2]) if len(sys.argv) > 2 else 300
    x, w, g, h, dx, t, S = system(path)
    gn = h * np.linalg.norm(g, axis=1)
    print(f"{path}: t = {t:g} s, {len(x)} particles, h·L∞(∇C) {gn.max():.3e}, h·rms {math.sqrt((gn**2).mean()):.2e}")
    b = -(w[:, None] * g).ravel()
    theta, wt = spectral_weight(S, b, k)
    lmax = abs(theta).max()
    print(f"Ritz values of S from b ({k} Lanczos steps): {theta.min():.3e} … {theta.max():.3e}")
    for eps in (1e-3, 1e-2, 1e-1):
        small = abs(theta) < eps * lmax
        print(f"  share of ‖b‖² in |λ| < {eps:g} λ_max: {wt[small].sum():.3f} (negative modes {wt[small & (theta < 0)].sum():.3f})")
    minres_history(S, b, w, h, dx, {1, 3, 10, 30, 100, 300, 1000})
    cell = 16 * dx
    nn = int(round(1 / cell))
    idx = (np.floor(x[:, 0] / cell).astype(int) % nn) * nn + np.floor(x[:, 1] / cell).astype(int) % nn
    cnt = np.bincount(idx, minlength=nn * nn)
    smooth = np.column_stack([np.bincount(idx, g[:, c], nn * nn) / cnt for c in range(2)])[idx]
    for name, v in (("smooth over 16Δ", smooth), ("rest", g - smooth)):
        vn = h * np.linalg.norm(v, axis=1)
        print(f"  h·∇C {name}: L∞ {vn.max():.2e}, rms {math.sqrt((vn**2).mean()):.2e}")
    nearest = cKDTree(x, boxsize=1.0).query(x, k=2)[0][:, 1] / dx
    top = np.argsort(-gn)[:30]
    print(f"nearest-neighbour distance/Δ: all particles median {np.median(nearest):.2f}, 1st percentile "
          f"{np.percentile(nearest, 1):.2f}; the 30 largest h|∇C_i|: median {np.median(nearest[top]):.2f}")
    print(f"volume/mean: the 30 largest h|∇C_i| {np.median(w[top]) / w.mean():.3f}; "
          f"particles above 0.5 × L∞: {(gn > 0.5 * gn.max()).sum()}")


if __name__ == "__main__":
    main()
