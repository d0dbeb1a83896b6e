#!/usr/bin/env python3
"""Regenerates the armcal-vs-OpenCV comparison of docs/performance.md, in one run on one machine.

For N in (28, 1000, 10000) and noise in (0, 1 deg / 1 mm per axis), it generates a dataset with
shared/peers/gen_axyb.py, runs shared/peers/opencv_peer.py on it (OpenCV and SciPy), then
armcal's closed forms on the same file (cargo bench --bench handeye_peers), and prints both
tables. Needs a Python with opencv-python-headless, numpy and scipy (see shared/peers/README.md):

    python3 -m venv ~/.venvs/peers && ~/.venvs/peers/bin/pip install opencv-python-headless numpy scipy
    ~/.venvs/peers/bin/python benches/peers/compare.py [--peers ../shared/peers] [--ns 28 1000 10000]
"""
import argparse
import os
import subprocess
import sys
import tempfile

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.dirname(os.path.dirname(here))

ap = argparse.ArgumentParser()
ap.add_argument("--peers", default=os.path.join(root, "..", "shared", "peers"))
ap.add_argument("--ns", type=int, nargs="+", default=[28, 1000, 10000])
ap.add_argument("--seed", type=int, default=0)
a = ap.parse_args()

out = tempfile.mkdtemp(prefix="armcal-peers-")
files = []
for n in a.ns:
    for rot, trans, tag in [(0.0, 0.0, "exact"), (1.0, 1.0, "1deg1mm")]:
        path = os.path.join(out, f"axyb_n{n}_{tag}.json")
        subprocess.run([sys.executable, os.path.join(a.peers, "gen_axyb.py"), path, "--n", str(n), "--seed", str(a.seed),
                        "--rot-sigma-deg", str(rot), "--trans-sigma-mm", str(trans)], check=True, stdout=subprocess.DEVNULL)
        files.append(path)

print("## OpenCV / SciPy (shared/peers/opencv_peer.py)\n", flush=True)
subprocess.run([sys.executable, os.path.join(a.peers, "opencv_peer.py"), *files], check=True)
print("\n## armcal (benches/handeye_peers.rs)\n", flush=True)
subprocess.run(["cargo", "bench", "-q", "--bench", "handeye_peers", "--", *files], check=True, cwd=root)
