#!/usr/bin/env python3
"""Regenerates the hand-eye comparison of docs/performance.md in one run on one machine:
armcal (benches/handeye_peers.rs, release build) beside OpenCV and SciPy
(benches/peers/opencv_peer.py) on the same datasets from benches/peers/gen_axyb.py.

  (a) agreement at zero noise: the largest difference between armcal's and OpenCV's estimate
      of the same method (TSAI, PARK, DANIILIDIS, SHAH, LI) over several seeds, N = 28;
  (b) accuracy: mean rotation / translation error over 100 seeds at N = 28, 1°/1 mm per axis
      on both pose streams, for every OpenCV method, SciPy's least_squares and armcal's;
  (b′) the same on the hard sets (--max-roll-deg 180: hand-eye rotations and motions near
      180°), mean and largest error of the AX = XB methods;
  (c) time per solve (median) at N = 28, 1000 and 10,000 for both, in the same run.

Needs a Python with opencv-python-headless, numpy and scipy (benches/peers/SOURCE.txt):

    python3 -m venv ~/.venvs/peers && ~/.venvs/peers/bin/pip install opencv-python-headless numpy scipy
    ~/.venvs/peers/bin/python benches/peers/compare.py [--peers benches/peers] [--seeds 100]

Prints markdown tables (and the machine) on stdout; takes a few minutes (the O(N²) OpenCV
AX = XB methods at N = 1000 take seconds each).
"""
import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile

for _k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_k] = "1"

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.dirname(os.path.dirname(here))

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("--peers", default=os.path.join(root, "benches", "peers"))
ap.add_argument("--seeds", type=int, default=100, help="seeds of the accuracy table")
ap.add_argument("--agreement-seeds", type=int, default=5)
ap.add_argument("--hard-seeds", type=int, default=20, help="seeds of the near-180° table")
ap.add_argument("--ns", type=int, nargs="+", default=[28, 1000, 10000], help="sizes of the timing table")
ap.add_argument("--out", default=None, help="keep the datasets and raw results here")
a = ap.parse_args()

sys.path.insert(0, os.path.abspath(a.peers))
import cv2  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402

import gen_axyb  # noqa: E402
import opencv_peer  # noqa: E402

cv2.setNumThreads(1)
out = a.out or tempfile.mkdtemp(prefix="armcal-compare-")
os.makedirs(out, exist_ok=True)


def dataset(n, seed, noisy, max_roll_deg=90.0):
    tag = ("1deg1mm" if noisy else "exact") + ("" if max_roll_deg == 90.0 else f"_roll{max_roll_deg:g}")
    path = os.path.join(out, f"axyb_n{n}_s{seed}_{tag}.json")
    if not os.path.exists(path):
        rot, trans = (np.radians(1.0), 1.0) if noisy else (0.0, 0.0)
        gen_axyb.write_dataset(path, gen_axyb.generate(n, seed=seed, rot_sigma=rot, trans_sigma=trans,
                                                       max_roll_deg=max_roll_deg))
    return path


def armcal(files, tag, accuracy_only):
    res = os.path.join(out, f"armcal_{tag}.json")
    cmd = ["cargo", "bench", "-q", "--bench", "handeye_peers", "--", "--json-out", res]
    if accuracy_only:
        cmd.append("--accuracy-only")
    subprocess.run(cmd + files, check=True, cwd=root, stdout=subprocess.DEVNULL)
    return json.load(open(res))["records"]


def peer(files, tag, extra):
    res = os.path.join(out, f"opencv_{tag}.json")
    subprocess.run([sys.executable, os.path.join(a.peers, "opencv_peer.py"), *files, "--json-out", res, *extra],
                   check=True, stdout=subprocess.DEVNULL)
    return json.load(open(res))["records"]


def homogeneous(r, t):
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = np.asarray(t).ravel()
    return m


def opencv_estimates(path):
    """OpenCV's estimates of the five methods armcal implements (mm)."""
    ds = opencv_peer.Dataset(path)
    rg, tg = ds.split(ds.g2b)
    rt, tt = ds.split(ds.t2c)
    est = {}
    for name, flag in opencv_peer.HAND_EYE:
        if name in ("TSAI", "PARK", "DANIILIDIS"):
            r, t = cv2.calibrateHandEye(rg, tg, rt, tt, method=flag)
            est[(name, "cam2gripper")] = homogeneous(r, t)
    rw, tw = ds.split(ds.w2c)
    rb, tb = ds.split(ds.b2g)
    for name, flag in opencv_peer.ROBOT_WORLD:
        rx, tx, rz, tz = cv2.calibrateRobotWorldHandEye(rw, tw, rb, tb, method=flag)
        est[(name, "X:base2world")] = homogeneous(rx, tx)
        est[(name, "Y:gripper2cam")] = homogeneous(rz, tz)
    return est


def fmt(v):
    return "—" if v is None else (f"{v:.2e}" if abs(v) < 1e-2 else f"{v:.3f}" if abs(v) < 100 else f"{v:.1f}")


def ms(us):
    if us is None:
        return "not run (O(N²))"
    return f"{us:.1f} µs" if us < 1000 else f"{us / 1000:.2f} ms" if us < 1e6 else f"{us / 1e6:.2f} s"


def machine():
    model, cores = platform.processor() or "?", os.cpu_count()
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    rustc = subprocess.run(["rustc", "--version"], capture_output=True, text=True).stdout.strip()
    return (f"{model}, {cores} cores, {platform.system()} {platform.release()}; {rustc}; OpenCV {cv2.__version__}, "
            f"numpy {np.__version__}, scipy {scipy.__version__} (one thread); {datetime.date.today().isoformat()}")


print(f"Machine: {machine()}\n")

# ---------------------------------------------------------------------------------- (a)
files = [dataset(28, s, False) for s in range(a.agreement_seeds)]
ours = armcal(files, "agreement", True)
worst = {}
for path in files:
    name = os.path.basename(path)
    theirs = opencv_estimates(path)
    for r in ours:
        method = "LI" if r["method"] == "LI_MM" else r["method"]
        key = (method, r["target"])
        if r["dataset"] != name or key not in theirs or r["method"] == "LI":
            continue
        e = np.asarray(r["estimate_mm"])
        dr = opencv_peer.rot_err_deg(e[:3, :3], theirs[key][:3, :3])
        dt = float(np.linalg.norm(e[:3, 3] - theirs[key][:3, 3]))
        # The unit-free LI agrees at zero noise too; it is checked as well.
        w = worst.setdefault(method, [0.0, 0.0])
        w[0], w[1] = max(w[0], dr), max(w[1], dt)
    for r in ours:
        if r["dataset"] == name and r["method"] == "LI":
            e = np.asarray(r["estimate_mm"])
            t = theirs[("LI", r["target"])]
            w = worst.setdefault("LI (unit-free rows)", [0.0, 0.0])
            w[0] = max(w[0], opencv_peer.rot_err_deg(e[:3, :3], t[:3, :3]))
            w[1] = max(w[1], float(np.linalg.norm(e[:3, 3] - t[:3, 3])))
print(f"### (a) Agreement with OpenCV at zero noise (N = 28, {len(files)} seeds, largest difference)\n")
print("| method | rotation (deg) | translation (mm) | ≤ 1e-6 |")
print("|---|---:|---:|---|")
for m, (dr, dt) in worst.items():
    print(f"| {m} | {dr:.1e} | {dt:.1e} | {'yes' if max(dr, dt) <= 1e-6 else 'NO'} |")

# ---------------------------------------------------------------------------------- (b)
files = [dataset(28, s, True) for s in range(a.seeds)]
ours = armcal(files, "accuracy", True)
theirs = peer(files, "accuracy", ["--accuracy-only"])
# Same-data check of LI_MM against OpenCV's LI with noise (they are the same computation).
li_gap = 0.0
for path in files[:10]:
    name = os.path.basename(path)
    cv = opencv_estimates(path)
    for r in ours:
        if r["dataset"] == name and r["method"] == "LI_MM":
            li_gap = max(li_gap, float(np.abs(np.asarray(r["estimate_mm"]) - cv[("LI", r["target"])]).max()))
acc = {}
for source, records in (("OpenCV", theirs), ("armcal", ours)):
    for r in records:
        if r.get("rot_err_deg") is None or r["method"] == "CONV_PROBE":
            continue
        who = "SciPy" if r["method"].startswith("LSQ") else source
        key = (r["target"], who, r["method"])
        acc.setdefault(key, []).append((r["rot_err_deg"], r["trans_err_mm"]))
print(f"\n### (b) Accuracy: mean error over {a.seeds} seeds, N = 28, 1°/1 mm per axis on both streams\n")
print("| target | library | method | rotation (deg) | translation (mm) |")
print("|---|---|---|---:|---:|")
order = {"cam2gripper": 0, "X:base2world": 1, "Y:gripper2cam": 2}
for key in sorted(acc, key=lambda k: (order[k[0]], k[1] != "OpenCV", k[1], k[2])):
    v = np.asarray(acc[key])
    print(f"| {key[0]} | {key[1]} | {key[2]} | {v[:, 0].mean():.3f} | {v[:, 1].mean():.2f} |")
print(f"\nLI_MM (armcal's `li_scaled` with mm rows) vs OpenCV's LI on the first 10 noisy files: largest "
      f"matrix-entry difference {li_gap:.1e} (mm for translations).")

# ---------------------------------------------------------------------------------- (b′)
# The hard sets: the camera rolled up to ±180° about its axis (gen_axyb.py --max-roll-deg 180),
# so that the hand-eye rotation or many relative motions come near 180° (one of the first 20
# made consecutive-motion Tsai return X 114° from the truth).
files = [dataset(28, s, True, 180.0) for s in range(a.hard_seeds)]
ours = armcal(files, "hard", True)
theirs = peer(files, "hard", ["--accuracy-only"])
hard = {}
for who, records in (("OpenCV", theirs), ("armcal", ours)):
    for r in records:
        if r.get("target") == "cam2gripper" and r.get("rot_err_deg") is not None \
                and r["method"] in ("TSAI", "PARK", "DANIILIDIS"):
            hard.setdefault((r["method"], who), []).append((r["rot_err_deg"], r["trans_err_mm"]))
print(f"\n### (b′) Near 180°: {a.hard_seeds} seeds with `--max-roll-deg 180`, N = 28, 1°/1 mm (cam2gripper)\n")
print("| method | library | mean rotation (deg) | largest rotation (deg) | mean translation (mm) | largest translation (mm) |")
print("|---|---|---:|---:|---:|---:|")
for key in sorted(hard):
    v = np.asarray(hard[key])
    print(f"| {key[0]} | {key[1]} | {v[:, 0].mean():.3f} | {v[:, 0].max():.2f} | {v[:, 1].mean():.2f} | {v[:, 1].max():.1f} |")

# ---------------------------------------------------------------------------------- (c)
files = [dataset(n, 0, True) for n in a.ns]
ours = armcal(files, "timing", False)
theirs = peer(files, "timing", [])
pairs = [("TSAI", "TSAI"), ("PARK", "PARK"), ("DANIILIDIS", "DANIILIDIS"), ("SHAH", "SHAH"), ("LI", "LI"),
         ("LM", "LSQ_lm"), ("LM_AXXB", "LSQ_lm"), ("LM_KNOWN", "LSQ_lm")]
print("\n### (c) Median time per solve, same run, one thread (1°/1 mm, seed 0)\n")
print("| armcal method | armcal | peer | peer time | peer / armcal |")
print("|---|---:|---|---:|---:|")
for n in a.ns:
    name = os.path.basename(dataset(n, 0, True))
    for mine, their in pairs:
        t_ours = next((r["time_us_median"] for r in ours if r["dataset"] == name and r["method"] == mine), None)
        t_them = next((r["time_us_median"] for r in theirs if r["dataset"] == name and r["method"] == their), None)
        if t_them is not None and np.isnan(t_them):
            t_them = None
        who = "SciPy least_squares lm (from SHAH, init not timed)" if their == "LSQ_lm" else f"OpenCV {their}"
        ratio = f"{t_them / t_ours:.0f}×" if t_them and t_ours else "—"
        print(f"| {mine} (N = {n}) | {ms(t_ours)} | {who} | {ms(t_them)} | {ratio} |")
print(f"\n(datasets and raw results in {out})")
