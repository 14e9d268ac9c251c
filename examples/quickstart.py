"""The paper's Table 1: f = 1 on 10 irregular particles in [0, 10], by SPH and by IFPM.

    IFPM_LIBRARY=build/src/libifpm.so PYTHONPATH=bindings/python /usr/bin/python3 examples/quickstart.py
"""
import numpy as np

import ifpm

x = np.array([0.3770, 2.3160, 3.9550, 4.8890, 6.2410, 6.7910, 7.9620, 8.8520, 9.1330, 9.8800])
f = np.ones_like(x)

particles = ifpm.Particles(x)  # (n,) in 1D, (n, dim) in 2D and 3D
particles.voronoi1d(0.0, 10.0)  # volumes: each particle's cell, clipped to the domain
kernel = ifpm.Kernel("cubic_spline", 1, 1.0)  # dim 1, smoothing length h = 1

sph = ifpm.Approximator("sph", particles, kernel=kernel)  # plans once ...
improved = ifpm.Approximator("ifpm", particles)  # IFPM needs no kernel
sph_value, sph_grad = sph.apply(f)  # ... applies to any field: value (n,), gradient (n, dim)
ifpm_value, ifpm_grad = improved.apply(f)

print(f"{'x':>7} {'SPH f':>8} {'error':>8} {'IFPM f':>8} {'error/1e-15':>12}")
for xi, s, i in zip(x, sph_value, ifpm_value):
    print(f"{xi:7.4f} {s:8.4f} {s - 1:8.4f} {i:8.4f} {(i - 1) / 1e-15:12.4f}")
print(f"IFPM particles flagged as degenerate: {improved.count_flagged}")
