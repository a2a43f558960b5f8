#!/usr/bin/env python3
"""Where the Taylor–Green error of a snapshot comes from (docs/validation.md, Table 1 discussion).

For each snapshot (an asphodel TGV run's snapshots/snap_NNNNNN.h5; L = U = 1, nu = 0.01):

* l2_vx            volume-weighted RMS of v_x - v_x,exact (what summary.json reports at t = 1);
* amplitude        A/E - 1, A the least-squares amplitude of the v_x mode, E = exp(-8 pi^2 nu t):
                   the part of the error that is a too slow or too fast decay;
* residual         the RMS of v_x - A * mode: the error that is not amplitude (shape, noise);
* nu_eff/nu        the Rayleigh quotient of the Morris viscous operator (S-9, eta^2 = 1e-4 h^2,
                   Wendland C2) on the v_x mode, on the snapshot's own particles and volumes:
                   the viscosity the solver actually applies to the vortex there;
* corrected        the same with each pair scaled by (c_i + c_j)/2, c_i = 2 / tr M_i,
                   M_i = -1/2 sum_j w_j F_ij x_ij (x) x_ij (the second moment the Morris sum
                   needs to be the identity), as `viscosity.second_moment_correction` does;
* longitudinal     the RMS of the curl-free (compressible, acoustic) part of the v_x error,
                   from a volume-weighted Fourier transform of the velocity error over
                   |k_x|, |k_y| <= 8 (the incompressible solution has none).

The decay error of the mode is about 8 pi^2 nu t * (1 - nu_eff/nu) = 0.79 (1 - nu_eff/nu) at t = 1.

usage: python3 scripts/tgv_error_split.py SNAPSHOT.h5 [...]   (needs numpy, scipy, h5py)
"""
import sys

import h5py
import numpy as np
from scipy.spatial import cKDTree

NU = 0.01


def split(path):
    with h5py.File(path, "r") as f:
        x = f["position"][:] % 1.0
        v = f["velocity"][:]
        w = f["volume"][:]
        h = float(f.attrs["h"])
        t = float(f.attrs["time"])
    k = 2.0 * np.pi
    e = np.exp(-8.0 * np.pi**2 * NU * t)
    phi = -np.cos(k * x[:, 0]) * np.sin(k * x[:, 1])
    wsum = w.sum()
    a = (w * v[:, 0] * phi).sum() / (w * phi**2).sum()
    l2 = np.sqrt((w * (v[:, 0] - e * phi) ** 2).sum() / wsum)
    residual = np.sqrt((w * (v[:, 0] - a * phi) ** 2).sum() / wsum)

    i, j = cKDTree(x, boxsize=1.0).query_pairs(2.0 * h, output_type="ndarray").T
    d = x[i] - x[j]
    d -= np.round(d)
    r = np.sqrt((d**2).sum(1))
    q = r / h
    dw = -(35.0 * q / (4.0 * np.pi * h**3)) * (1.0 - q / 2.0) ** 3  # W'(r), Wendland C2 in 2-D
    eta2 = 1e-4 * h * h
    fij = 2.0 * r * dw / (r * r + eta2)  # 2 x_ij.grad W_ij / (r^2 + eta^2)
    tr_m = np.zeros(len(x))
    g = -0.5 * fij * r * r
    np.add.at(tr_m, i, w[j] * g)
    np.add.at(tr_m, j, w[i] * g)
    c = 2.0 / tr_m

    def quotient(f):
        lap = np.zeros(len(x))
        np.add.at(lap, i, w[j] * f * (phi[i] - phi[j]))
        np.add.at(lap, j, w[i] * f * (phi[j] - phi[i]))
        return (w * phi * lap).sum() / (w * phi * (-2.0 * k * k) * phi).sum()

    return t, l2, a / e - 1.0, residual, quotient(fij), quotient(fij * 0.5 * (c[i] + c[j])), longitudinal(x, v, w, t)


def longitudinal(x, v, w, t, kmax=8):
    """RMS of the x-component of the curl-free part of v - v_exact (modes |k_x|, |k_y| <= kmax)."""
    e = np.exp(-8.0 * np.pi**2 * NU * t)
    k = 2.0 * np.pi
    err = v - e * np.stack([-np.cos(k * x[:, 0]) * np.sin(k * x[:, 1]), np.sin(k * x[:, 0]) * np.cos(k * x[:, 1])], 1)
    ww = w / w.sum()
    total = 0.0
    for kx in range(-kmax, kmax + 1):
        for ky in range(-kmax, kmax + 1):
            if kx == 0 and ky == 0:
                continue
            ph = ww * np.exp(-1j * k * (kx * x[:, 0] + ky * x[:, 1]))
            ex, ey = (ph * err[:, 0]).sum(), (ph * err[:, 1]).sum()
            # x-component of the projection onto k: k_x (k . e) / |k|^2
            total += abs(kx * (kx * ex + ky * ey) / (kx * kx + ky * ky)) ** 2
    return np.sqrt(total)


def main():
    print("snapshot  t  l2_vx  amplitude  residual  nu_eff/nu  corrected  longitudinal")
    for p in sys.argv[1:]:
        t, l2, amp, res, nu, nuc, lon = split(p)
        print(f"{p}  {t:.3f}  {l2:.4e}  {100 * amp:+.3f} %  {res:.3e}  {nu:.5f}  {nuc:.5f}  {lon:.3e}")


if __name__ == "__main__":
    main()
