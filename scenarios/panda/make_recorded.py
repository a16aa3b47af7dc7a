"""Writes scenarios/panda/recorded.csv (the data of recorded.toml) from waypoints.toml's reference."""
import numpy as np, nnadapt
from nnadapt import _core
sc = nnadapt.load_scenario("scenarios/panda/waypoints.toml")
ext = _core.External.from_scenario(sc._inner)
names = nnadapt.load_plant("panda").joint_names
t = np.round(np.arange(0.0, 6.0 + 1e-9, 0.02), 10)
rows = [np.concatenate([[ti], *map(np.asarray, ext.reference(ti))]) for ti in t]
head = ["t"] + names + [f"qd_{n}" for n in names] + [f"qdd_{n}" for n in names]
with open("scenarios/panda/recorded.csv", "w") as f:
    f.write("# A Panda trajectory as a robot logs it: positions, velocities and accelerations every 20 ms.\n")
    f.write("# Made from scenarios/panda/waypoints.toml's reference (Ruckig), sampled by nnadapt's External.reference:\n")
    f.write("#   .venv/bin/python scenarios/panda/make_recorded.py\n")
    f.write(",".join(head) + "\n")
    for r in rows:
        f.write(",".join(f"{x:.10g}" for x in r) + "\n")
