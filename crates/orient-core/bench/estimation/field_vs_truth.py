"""What the magnetometer says about north, given the motion-capture truth.

For each BROAD CSV, fits the samples to `m = R_trueᵀ e + b` by linear least
squares (the world field `e` and a body-fixed offset `b`, six unknowns), and
again with `b = 0`. Prints the field's declination from the truth's north
(deg, positive toward east) both ways, the offset (field units: µT in BROAD)
and the rms residual both ways. Where the two residuals are equal, the
recording cannot tell a body-fixed offset from a turned north, even with the
truth (BENCHMARKS.md §9, "evening").

Usage (numpy only): python3 field_vs_truth.py FILE.csv [FILE.csv ...]
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import evaluate as ev  # noqa: E402


def body_to_world(q):
    """(N,4) unit quaternions (w, x, y, z) → (N,3,3) rotation matrices."""
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def fit(path):
    d = ev.load(path)
    known = np.isfinite(d["truth"][:, 0])
    r = body_to_world(d["truth"][known])
    m = d["mag"][known]
    n = len(m)
    a = np.zeros((3 * n, 6))
    a[:, :3] = np.transpose(r, (0, 2, 1)).reshape(3 * n, 3)
    a[:, 3:] = np.tile(np.eye(3), (n, 1))
    y = m.reshape(3 * n)
    x, *_ = np.linalg.lstsq(a, y, rcond=None)
    x0, *_ = np.linalg.lstsq(a[:, :3], y, rcond=None)
    rms = lambda res: float(np.sqrt(np.mean(res ** 2)))
    decl = lambda e: float(np.rad2deg(np.arctan2(e[0], e[1])))
    return dict(
        decl=decl(x[:3]), decl_no_offset=decl(x0), offset=x[3:],
        rms=rms(y - a @ x), rms_no_offset=rms(y - a[:, :3] @ x0),
    )


def main():
    for path in sys.argv[1:]:
        f = fit(path)
        print(f"{os.path.basename(path)[:34]:34s} declination {f['decl']:6.2f} "
              f"(no offset: {f['decl_no_offset']:6.2f})  offset "
              f"{np.array2string(f['offset'], precision=2)} |{np.linalg.norm(f['offset']):.2f}|  "
              f"rms {f['rms']:.2f} (no offset: {f['rms_no_offset']:.2f})")


if __name__ == "__main__":
    main()
