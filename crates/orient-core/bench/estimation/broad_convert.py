#!/usr/bin/env python3
"""Converts BROAD trials from the dataset's published HDF5 or .mat files into the CSV
layout of ../shared/data/broad (see ../shared/data/README.md), so that the
estimation benchmark can run on trials that are not in ../shared/.

Usage: broad_convert.py DATA_DIR OUT_DIR [--check SHARED_CSV_DIR]
  DATA_DIR holds `*.hdf5` and/or `*.mat` (the two are the same data; a trial
  present in both is read from its HDF5 file).

Columns written: t_ns (sample index x 1e9 / sampling_rate, rounded), gyr_*,
acc_*, mag_* (as stored), gt_qx, gt_qy, gt_qz, gt_qw (the file's `opt_quat`,
stored w first, reordered to x, y, z, w; NaN kept), movement (0/1).

--check: for each converted trial that is also in SHARED_CSV_DIR, compares
every value with the shared CSV (they were converted from the same data) and
exits non-zero on the first difference; this is how the conversion is known
to match the shared files' layout.
"""
import argparse
import csv
import math
import pathlib
import sys

import h5py
import numpy as np
import scipy.io


def load(path):
    if path.suffix == ".mat":
        m = scipy.io.loadmat(path)
        return float(m["sampling_rate"][0, 0]), m, m["movement"].reshape(-1)
    with h5py.File(path, "r") as f:
        d = {k: np.asarray(f[k]) for k in ("imu_gyr", "imu_acc", "imu_mag", "opt_quat")}
        return float(f.attrs["sampling_rate"]), d, np.asarray(f["movement"])


def rows(path):
    fs, d, movement = load(path)
    gyr, acc, mag, quat = (d[k] for k in ("imu_gyr", "imu_acc", "imu_mag", "opt_quat"))
    for i in range(len(gyr)):
        w, x, y, z = quat[i]
        yield [round(i * 1e9 / fs), *gyr[i], *acc[i], *mag[i], x, y, z, w, int(bool(movement[i]))]


HEADER = ["t_ns", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z", "mag_x", "mag_y",
          "mag_z", "gt_qx", "gt_qy", "gt_qz", "gt_qw", "movement"]


def fmt(v):
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    v = float(v)
    return "nan" if math.isnan(v) else repr(v)


def same(a, b):
    fa, fb = float(a), float(b)
    return (math.isnan(fa) and math.isnan(fb)) or fa == fb


def check(out_csv, shared_csv):
    with open(out_csv) as fa, open(shared_csv) as fb:
        ra, rb = csv.reader(fa), csv.reader(fb)
        if next(ra) != next(rb):
            sys.exit(f"{shared_csv.name}: header differs")
        n = 0
        for la, lb in zip(ra, rb, strict=True):
            for col, a, b in zip(HEADER, la, lb):
                if not same(a, b):
                    sys.exit(f"{shared_csv.name} row {n}: {col} {a} != {b}")
            n += 1
    print(f"  {shared_csv.name}: {n} rows equal the shared CSV")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("data_dir", type=pathlib.Path)
    ap.add_argument("out_dir", type=pathlib.Path)
    ap.add_argument("--check", type=pathlib.Path, help="shared CSV dir to compare with")
    a = ap.parse_args()
    a.out_dir.mkdir(parents=True, exist_ok=True)
    trials = {h.stem: h for h in a.data_dir.glob("*.mat")}
    trials.update({h.stem: h for h in a.data_dir.glob("*.hdf5")})
    files = [trials[k] for k in sorted(trials)]
    if not files:
        sys.exit(f"no .hdf5 or .mat files in {a.data_dir}")
    for h in files:
        out = a.out_dir / (h.stem + ".csv")
        with open(out, "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(HEADER)
            for r in rows(h):
                w.writerow([fmt(v) for v in r])
        print(f"{h.name} -> {out}")
        if a.check and (a.check / out.name).exists():
            check(out, a.check / out.name)


if __name__ == "__main__":
    main()
