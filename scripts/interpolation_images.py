#!/usr/bin/env python3
"""Worst image of interpolation kernels read on a band-limited finer grid.

An interpolation kernel h (continuous, support +-L samples) reading a line
at nu cycles per sample of its grid passes it with gain H(nu) and images it
to m -+ nu (m = 1, 2) with gain H(m -+ nu), H the kernel's continuous
Fourier transform. Printed: the worst image relative to the pass gain, in
dB, at the anti-alias edge nu = 0.45 / factor of grids 2, 4 and 8 times
finer than the record's. The figures quoted by
src/evidence/tsa.rs::UPSAMPLE_FACTOR come from this script:
Keys' cubic (a = -1/2) on 8x: -67.0 dB; on 4x: -47.3 dB; six-point
Lagrange on 4x: -76.5 dB.

Requires numpy. Run: python3 scripts/interpolation_images.py
"""
import numpy as np


def keys_cubic(t):
    t = np.abs(t)
    a = -0.5
    return np.where(
        t < 1,
        (a + 2) * t**3 - (a + 3) * t**2 + 1,
        np.where(t < 2, a * t**3 - 5 * a * t**2 + 8 * a * t - 4 * a, 0.0),
    )


def lagrange(points):
    """Kernel of `points`-point Lagrange interpolation (points even): the
    weight a sample at signed distance t from the read position gets."""
    nodes = np.arange(-points // 2 + 1, points // 2 + 1)

    def h(t):
        t = np.asarray(t, float)
        i = np.floor(t)
        u = t - i
        j = -i  # the sample is node j of the read at fractional offset u
        w = np.ones_like(t)
        for m in nodes:
            w = w * np.where(m == j, 1.0, (u - m) / np.where(m == j, 1.0, j - m))
        return np.where((j >= nodes[0]) & (j <= nodes[-1]), w, 0.0)

    return h


def response(h, support, f):
    t = np.linspace(-support, support, 400001)
    dt = t[1] - t[0]
    return np.array([np.sum(h(t) * np.cos(2 * np.pi * ff * t)) * dt for ff in f])


def main():
    kernels = [
        ("Keys cubic", keys_cubic, 2),
        ("Lagrange 4", lagrange(4), 2),
        ("Lagrange 6", lagrange(6), 3),
        ("Lagrange 8", lagrange(8), 4),
    ]
    print("kernel        grid  nu      pass      worst image")
    for name, h, support in kernels:
        for factor in (8, 4, 2):
            nu = 0.45 / factor
            gain = response(h, support, [nu])[0]
            images = response(h, support, [1 - nu, 1 + nu, 2 - nu, 2 + nu])
            worst_db = 20 * np.log10(np.max(np.abs(images)) / abs(gain))
            print(f"{name:12s}  {factor}x   {nu:.4f}  {gain:.5f}  {worst_db:7.1f} dB")


if __name__ == "__main__":
    main()
