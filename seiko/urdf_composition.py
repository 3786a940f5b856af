"""Several URDF robots as one: two Franka arms side by side, a mobile base and an arm...

Each part is copied with every link and joint name prefixed (``left_panda_joint1``), and its
root link is attached to a common ``world`` link by a fixed joint at the part's placement. The
result is one URDF document, loaded like any other; ``package://`` mesh paths are kept.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class UrdfPart:
    urdf: Path
    prefix: str
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad, fixed-axis roll, pitch, yaw


def compose_urdf(parts: list[UrdfPart], name: str = "composed") -> str:
    if len({p.prefix for p in parts}) != len(parts):
        raise ValueError("every composed part needs its own prefix")
    robot = ET.Element("robot", name=name)
    ET.SubElement(robot, "link", name="world")
    for part in parts:
        tree = ET.parse(part.urdf).getroot()
        links = {link.get("name") for link in tree.findall("link")}
        children = {joint.find("child").get("link") for joint in tree.findall("joint")}
        roots = sorted(links - children)
        if len(roots) != 1:
            raise ValueError(f"{part.urdf}: expected one root link, found {roots}")
        for element in tree:
            # Links and joints only: transmissions and simulator tags name joints of their own.
            if element.tag not in ("link", "joint"):
                continue
            copy = ET.fromstring(ET.tostring(element))
            copy.set("name", part.prefix + copy.get("name"))
            for tag in ("parent", "child"):
                ref = copy.find(tag)
                if ref is not None:
                    ref.set("link", part.prefix + ref.get("link"))
            mimic = copy.find("mimic")
            if mimic is not None:
                mimic.set("joint", part.prefix + mimic.get("joint"))
            robot.append(copy)
        mount = ET.SubElement(robot, "joint", name=f"{part.prefix}mount", type="fixed")
        ET.SubElement(mount, "parent", link="world")
        ET.SubElement(mount, "child", link=part.prefix + roots[0])
        ET.SubElement(
            mount, "origin",
            xyz=" ".join(repr(float(x)) for x in part.translation),
            rpy=" ".join(repr(float(x)) for x in part.rpy),
        )
    return ET.tostring(robot, encoding="unicode")
