"""Writes the bundled models of crates/nnadapt-sim/models/ (run once; the
outputs are committed). Panda and UR5 come from the installed
example-robot-data package (pip install example-robot-data): visuals,
collisions, transmissions and Gazebo tags are dropped, kinematics and
inertias are kept exactly as published. The Panda's finger joints become
fixed (the fingers' masses stay, merged into the hand): the bundled Panda has
the arm's 7 joints. Usage: .venv/bin/python scripts/make_models.py"""
from __future__ import annotations

import glob
import os
import sys
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "crates", "nnadapt-sim", "models")
DROP = {"visual", "collision", "transmission", "gazebo", "material"}


def robots_dir() -> str:
    hits = glob.glob(os.path.join(sys.prefix, "lib", "python*", "site-packages", "cmeel.prefix", "share", "example-robot-data", "robots"))
    if not hits:
        sys.exit("make_models: example-robot-data is not installed in this environment")
    return hits[0]


def strip(src: str, dst: str, header: str, fix_joints: tuple[str, ...] = ()) -> None:
    tree = ET.parse(src)
    root = tree.getroot()
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag in DROP:
                parent.remove(child)
    for j in root.findall("joint"):
        if j.get("name") in fix_joints:
            j.set("type", "fixed")
            for tag in ("axis", "limit", "mimic", "dynamics", "safety_controller"):
                for e in j.findall(tag):
                    j.remove(e)
    ET.indent(tree)
    body = ET.tostring(root, encoding="unicode")
    with open(dst, "w") as f:
        f.write('<?xml version="1.0"?>\n<!--\n' + header.strip() + "\n-->\n" + body + "\n")


def main() -> None:
    r = robots_dir()
    strip(os.path.join(r, "panda_description", "urdf", "panda.urdf"), os.path.join(OUT, "panda.urdf"),
          "Franka Emika Panda, from example-robot-data 6.0.0 (robots/panda_description/urdf/panda.urdf),\n"
          "Apache License 2.0 (models/LICENSE-panda). Changes by scripts/make_models.py: visuals and\n"
          "collisions dropped; panda_finger_joint1/2 made fixed (7 actuated joints).",
          fix_joints=("panda_finger_joint1", "panda_finger_joint2"))
    strip(os.path.join(r, "ur_description", "urdf", "ur5_robot.urdf"), os.path.join(OUT, "ur5.urdf"),
          "Universal Robots UR5, from example-robot-data 6.0.0 (robots/ur_description/urdf/ur5_robot.urdf),\n"
          "BSD licence (models/LICENSE-ur5). Changes by scripts/make_models.py: visuals, collisions,\n"
          "transmissions and Gazebo tags dropped.")
    print(f"make_models: wrote {OUT}/panda.urdf and {OUT}/ur5.urdf")


if __name__ == "__main__":
    main()
