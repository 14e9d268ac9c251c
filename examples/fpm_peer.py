"""FPM as a Python user writes it with numpy and scipy, against libifpm's FPM, one thread.

The peer is the whole-array formulation: one kd-tree query for every pair closer than the
support (scipy.spatial.cKDTree.query_pairs), the cubic spline and its gradient for all pairs at
once, the 3x3 moment matrices and right-hand sides summed per particle with numpy.bincount, and one batched
numpy.linalg.solve. It solves the same system as libifpm's FPM (test functions W and grad W,
unknowns f and grad f, unit volumes), so its gradient is checked against the library's on the
rows the library did not flag (a flagged row took a fallback or a widened support the peer does
not have) before any time is reported.

    IFPM_LIBRARY=build/src/libifpm.so PYTHONPATH=bindings/python OMP_NUM_THREADS=1 \\
        /usr/bin/python3 examples/fpm_peer.py [n] [repeats]       # default 200000 3
    ... examples/fpm_peer.py --check                               # 3000 points, no timing

Prints the medians of `repeats` runs of each and their ratio; --check only compares the two
(exit status 1 if they disagree, 77 without scipy), which make check runs.
"""
import statistics
import sys
import time

import numpy as np

import ifpm

try:
    from scipy.spatial import cKDTree
except ImportError:  # Debian: python3-scipy; make check installs it, a test without it skips
    print("fpm_peer: scipy is not installed (Debian: python3-scipy)")
    sys.exit(77)

SUPPORT = 2.0  # the cubic spline's support radius in units of h
SIGMA_2D = 10.0 / (7.0 * np.pi)


def cubic_spline_2d(r, h):
    """W(r) and dW/dr of the 2D cubic spline (Monaghan 1992), support 2h."""
    q = r / h
    near = q < 1.0
    s = 2.0 - q
    w = np.where(near, 1.0 - 1.5 * q * q + 0.75 * q ** 3, 0.25 * s ** 3)
    dwdq = np.where(near, -3.0 * q + 2.25 * q * q, -0.75 * s * s)
    scale = SIGMA_2D / (h * h)
    return scale * w, scale * dwdq / h


def peer_fpm(x, f, h):
    """Value and gradient of f at every particle by FPM, numpy/scipy only."""
    n = len(x)
    pairs = cKDTree(x).query_pairs(SUPPORT * h, output_type="ndarray")
    # Every neighbour pair in both directions, and each particle with itself (r = 0).
    i = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)])
    j = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)])
    offset = x[j] - x[i]
    r = np.hypot(offset[:, 0], offset[:, 1])
    w, dwdr = cubic_spline_2d(r, h)
    with np.errstate(invalid="ignore", divide="ignore"):
        radial = np.where(r > 0, dwdr / r, 0.0)
    # Test functions W, dW/dx_i, dW/dy_i (the gradient with respect to the particle i).
    test = np.stack([w, -radial * offset[:, 0], -radial * offset[:, 1]], axis=1)
    basis = np.stack([np.ones_like(r), offset[:, 0], offset[:, 1]], axis=1)
    # Per-particle sums by np.bincount (several times faster than np.add.at).
    moments = np.empty((n, 3, 3))
    rhs = np.empty((n, 3))
    for a in range(3):
        rhs[:, a] = np.bincount(i, weights=test[:, a] * f[j], minlength=n)
        for b in range(3):
            moments[:, a, b] = np.bincount(i, weights=test[:, a] * basis[:, b], minlength=n)
    solution = np.linalg.solve(moments, rhs[:, :, None])[:, :, 0]
    return solution[:, 0], solution[:, 1:]


def library_fpm(approx, particles, f):
    approx.init(particles)
    return approx.apply(f)


def random_cloud(n, seed):
    rng = np.random.default_rng(seed)
    x = rng.random((n, 2))
    dx = 1.0 / np.sqrt(n)
    return x, 1.2 * dx


def field(x):
    return np.sin(3.0 * x[:, 0]) * np.cos(2.0 * x[:, 1]) + x[:, 0] * x[:, 1]


def compare(x, h):
    """Largest gradient difference on unflagged rows, relative to the largest gradient."""
    f = field(x)
    particles = ifpm.Particles(x)
    approx = ifpm.Approximator("fpm", particles, kernel=ifpm.Kernel("cubic_spline", 2, h), threads=1)
    _, grad = approx.apply(f)
    _, flags = approx.diagnostics()
    _, peer_grad = peer_fpm(x, f, h)
    ok = flags == 0
    difference = np.max(np.abs(grad[ok] - peer_grad[ok])) / np.max(np.abs(grad[ok]))
    return approx, particles, f, difference, int(np.count_nonzero(~ok))


def median_time(run, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main(argv):
    if argv[1:] == ["--check"]:
        x, h = random_cloud(3000, 7)
        _, _, _, difference, flagged = compare(x, h)
        print(f"fpm_peer --check: n = 3000, {flagged} rows flagged, "
              f"largest gradient difference (relative) {difference:.2e}")
        return 0 if difference < 1e-9 else 1
    n = int(argv[1]) if len(argv) > 1 else 200000
    repeats = int(argv[2]) if len(argv) > 2 else 3
    x, h = random_cloud(n, 7)
    approx, particles, f, difference, flagged = compare(x, h)
    if difference >= 1e-9:
        print(f"fpm_peer: the peer disagrees with libifpm ({difference:.2e}); no timing")
        return 1
    library = median_time(lambda: library_fpm(approx, particles, f), max(repeats, 5))
    peer = median_time(lambda: peer_fpm(x, f, h), repeats)
    print(f"n = {n}, 2D random, h = 1.2 dx, cubic spline, one thread; gradients agree to "
          f"{difference:.1e} on the {n - flagged} unflagged rows")
    print(f"libifpm FPM init + apply: {library * 1e3:.1f} ms (median of {max(repeats, 5)})")
    print(f"numpy/scipy FPM:          {peer * 1e3:.1f} ms (median of {repeats})")
    print(f"ratio peer / libifpm:     {peer / library:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
