"""MJCF of a Tabletop scene: the gymnasium-robotics Fetch robot at a table with catalogue objects."""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

import mujoco
import yaml

TABLE_CENTER = (1.3, 0.75)
TABLE_HALF = (0.25, 0.35)
TABLE_TOP = 0.4


@dataclass(frozen=True)
class ObjectSpec:
    """One catalogue object: its name, kind (cube, can, plate, bowl, basket, button) and colour."""

    name: str
    kind: str
    color: str
    rgba: tuple[float, ...]
    dims: dict

    @property
    def graspable(self) -> bool:
        return self.kind in ("cube", "can")

    @property
    def rest_height(self) -> float:
        """Height of the body origin above the table top when the object rests on it."""
        if self.kind == "cube":
            return self.dims["half_size"]
        if self.kind == "can":
            return self.dims["half_height"]
        return 0.0

    @property
    def top_height(self) -> float:
        """Height of the object's top (or a container's rim) above the table top."""
        d = self.dims
        return {
            "cube": 2 * d.get("half_size", 0),
            "can": 2 * d.get("half_height", 0),
            "plate": 2 * d.get("half_height", 0),
            "bowl": d.get("wall_height", 0),
            "basket": d.get("wall_height", 0),
            "button": d.get("base_height", 0) + d.get("cap_height", 0),
        }[self.kind]

    @property
    def half_extent(self) -> float:
        """Half the side of the axis-aligned square the object covers on the table (cubes may turn)."""
        d = self.dims
        return {
            "cube": d.get("half_size", 0) * 1.25,
            "can": d.get("radius", 0),
            "plate": d.get("radius", 0),
            "bowl": d.get("radius", 0),
            "basket": d.get("half_size", 0),
            "button": d.get("half_size", 0),
        }[self.kind]


@cache
def catalogue() -> dict:
    """The object catalogue (``objects.yaml``): colours, objects, kinds and the parking spot."""
    text = resources.files(__package__).joinpath("objects.yaml").read_text()
    return yaml.safe_load(text)


@cache
def object_spec(name: str) -> ObjectSpec:
    cat = catalogue()
    if name not in cat["objects"]:
        raise ValueError(f"unknown object {name!r}; valid objects: {sorted(cat['objects'])}")
    entry = cat["objects"][name]
    return ObjectSpec(
        name=name,
        kind=entry["kind"],
        color=entry["color"],
        rgba=tuple(cat["colors"][entry["color"]]),
        dims=dict(cat["kinds"][entry["kind"]]),
    )


def _fetch_assets() -> Path:
    # Located without importing gymnasium_robotics, whose import registers (and warns about) its envs.
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("gymnasium-robotics is needed for the Fetch robot: pip install gymnasium-robotics")
    return Path(spec.submodule_search_locations[0]) / "envs" / "assets"


def _rgba(rgba) -> str:
    return " ".join(f"{c:.3f}" for c in rgba)


def _object_xml(spec: ObjectSpec, pos: tuple[float, float, float]) -> str:
    n, d, rgba = spec.name, spec.dims, _rgba(spec.rgba)
    x, y, z = pos
    if spec.kind == "cube":
        s = d["half_size"]
        return (
            f'<body name="{n}" pos="{x} {y} {z}"><joint name="{n}:joint" type="free" damping="0.01"/>'
            f'<geom name="{n}" type="box" size="{s} {s} {s}" rgba="{rgba}" mass="{d["mass"]}" '
            f'condim="4" friction="1 0.05 0.01"/></body>'
        )
    if spec.kind == "can":
        return (
            f'<body name="{n}" pos="{x} {y} {z}"><joint name="{n}:joint" type="free" damping="0.01"/>'
            f'<geom name="{n}" type="cylinder" size="{d["radius"]} {d["half_height"]}" rgba="{rgba}" '
            f'mass="{d["mass"]}" condim="4" friction="1 0.05 0.01"/></body>'
        )
    if spec.kind == "plate":
        return (
            f'<body name="{n}" pos="{x} {y} {z}"><geom name="{n}" type="cylinder" '
            f'size="{d["radius"]} {d["half_height"]}" pos="0 0 {d["half_height"]}" rgba="{rgba}"/></body>'
        )
    if spec.kind == "bowl":
        r, h, t, k = d["radius"], d["wall_height"], d["wall_thickness"], d["segments"]
        seg_half = math.pi * r / k * 1.08
        walls = []
        for i in range(k):
            a = 2 * math.pi * i / k
            walls.append(
                f'<geom type="box" size="{t / 2} {seg_half:.4f} {h / 2}" '
                f'pos="{r * math.cos(a):.4f} {r * math.sin(a):.4f} {h / 2}" '
                f'euler="0 0 {a:.4f}" rgba="{rgba}"/>'
            )
        floor = f'<geom name="{n}" type="cylinder" size="{r} 0.003" pos="0 0 0.003" rgba="{rgba}"/>'
        return f'<body name="{n}" pos="{x} {y} {z}">{floor}{"".join(walls)}</body>'
    if spec.kind == "basket":
        s, h, t = d["half_size"], d["wall_height"], d["wall_thickness"]
        walls = [
            f'<geom type="box" size="{t / 2} {s} {h / 2}" pos="{sx * s} 0 {h / 2}" rgba="{rgba}"/>' for sx in (-1, 1)
        ] + [f'<geom type="box" size="{s} {t / 2} {h / 2}" pos="0 {sy * s} {h / 2}" rgba="{rgba}"/>' for sy in (-1, 1)]
        floor = f'<geom name="{n}" type="box" size="{s} {s} 0.003" pos="0 0 0.003" rgba="{rgba}"/>'
        return f'<body name="{n}" pos="{x} {y} {z}">{floor}{"".join(walls)}</body>'
    if spec.kind == "button":
        s, bh, cr, ch, tr = (d[k] for k in ("half_size", "base_height", "cap_radius", "cap_height", "travel"))
        return (
            f'<body name="{n}" pos="{x} {y} {z}">'
            f'<geom name="{n}" type="box" size="{s} {s} {bh / 2}" pos="0 0 {bh / 2}" rgba="0.2 0.2 0.22 1"/>'
            f'<geom name="{n}:light" type="sphere" size="0.008" pos="{s * 0.7} {s * 0.7} {bh}" '
            f'rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0"/>'
            f'<body name="{n}:cap" pos="0 0 {bh + ch / 2}">'
            f'<joint name="{n}:joint" type="slide" axis="0 0 1" range="{-tr} 0" limited="true" '
            f'stiffness="300" damping="3" springref="0"/>'
            f'<geom name="{n}:cap" type="cylinder" size="{cr} {ch / 2}" rgba="{rgba}" mass="0.05"/>'
            f"</body></body>"
        )
    raise ValueError(f"unknown object kind {spec.kind!r}")


# The fingers' position servos (kp 30,000, as gymnasium-robotics' Fetch) squeeze with up to 30,000 x
# 0.05 m = 1,500 N when told to close. A 0.2 kg object's soft contacts give way under that: the
# fingers drove through a 4.6 cm can and it shot out sideways (the yellow can's expert failed on 2
# of 50 initial states; the policies dropped cans the same way). Closing is capped at 300 N, which
# the can's contacts hold (the fingers still sink well into it: MuJoCo's contact softness scales
# with the lighter body's mass), and with it every task's expert succeeds on all 50 initial states
# (docs/results/expert_success.md). Stiffer contacts (solimp 0.95-0.99, solref 0.008-0.01) were tried and
# held cans worse. Opening keeps the servo's full force (the upper bound is above what kp reaches).
FINGER_FORCE_RANGE = "-300 6000"


def scene_xml(object_names: list[str], zones: dict[str, tuple[float, float]]) -> str:
    """The MJCF text of a scene holding ``object_names`` and flat marked ``zones`` on the table."""
    assets = _fetch_assets()
    park = catalogue()["park"]
    bodies = []
    for i, name in enumerate(object_names):
        spec = object_spec(name)
        pos = (park["x"], park["y0"] - i * park["dy"], 0.05)
        bodies.append(_object_xml(spec, pos))
    excludes = [f'<exclude body1="{n}" body2="{n}:cap"/>' for n in object_names if object_spec(n).kind == "button"]
    zone_geoms = [
        f'<geom name="zone:{zname}" type="cylinder" size="0.06 0.0005" pos="{x} {y} {TABLE_TOP + 0.0005}" '
        f'rgba="0.95 0.9 0.3 0.6" contype="0" conaffinity="0"/>'
        for zname, (x, y) in zones.items()
    ]
    tx, ty = TABLE_CENTER
    hx, hy = TABLE_HALF
    return f"""<mujoco model="tabletop">
  <compiler angle="radian" coordinate="local" meshdir="{assets / "stls" / "fetch"}"
            texturedir="{assets / "textures"}"/>
  <option timestep="0.004"><flag warmstart="enable"/></option>
  <size njmax="2000" nconmax="500"/>
  <visual><global offwidth="640" offheight="640"/><quality shadowsize="1024"/></visual>
  <include file="{assets / "fetch" / "shared.xml"}"/>
  <worldbody>
    <geom name="floor0" pos="0.8 0.75 0" size="2 2 1" type="plane" condim="3" material="floor_mat"/>
    <include file="{assets / "fetch" / "robot.xml"}"/>
    <body pos="{tx} {ty} {TABLE_TOP / 2}" name="table0">
      <geom name="table0" size="{hx} {hy} {TABLE_TOP / 2}" type="box" mass="2000" material="table_mat"/>
    </body>
    {"".join(zone_geoms)}
    <body name="look_target" pos="1.3 0.75 0.42"/>
    <camera name="agentview" pos="2.0 0.75 1.3" mode="targetbody" target="look_target" fovy="45"/>
    <camera name="sideview" pos="1.3 1.75 1.1" mode="targetbody" target="look_target" fovy="45"/>
    {"".join(bodies)}
    <light directional="true" ambient="0.25 0.25 0.25" diffuse="0.8 0.8 0.8" specular="0.3 0.3 0.3"
           castshadow="false" pos="0 0 4" dir="0 0 -1" name="light0"/>
  </worldbody>
  <contact>{"".join(excludes)}</contact>
  <actuator>
    <position ctrllimited="true" ctrlrange="0 0.2" joint="robot0:l_gripper_finger_joint" kp="30000"
              forcelimited="true" forcerange="{FINGER_FORCE_RANGE}" name="robot0:l_gripper_finger_joint" user="1"/>
    <position ctrllimited="true" ctrlrange="0 0.2" joint="robot0:r_gripper_finger_joint" kp="30000"
              forcelimited="true" forcerange="{FINGER_FORCE_RANGE}" name="robot0:r_gripper_finger_joint" user="1"/>
  </actuator>
</mujoco>"""


# The eye-in-hand camera, in the gripper link's frame: behind and above the fingertips, looking
# down past them and a little ahead (robosuite's and LIBERO's robot0_eye_in_hand, for this hand).
WRIST_CAMERA = {"pos": [-0.03, 0.0, -0.06], "xyaxes": [0.0, 1.0, 0.0, -0.25, 0.0, -1.0], "fovy": 75.0}


def scene_model(object_names: list[str], zones: dict[str, tuple[float, float]]) -> mujoco.MjModel:
    """The compiled scene of :func:`scene_xml`, with the ``wrist`` camera on the gripper."""
    spec = mujoco.MjSpec.from_string(scene_xml(object_names, zones))
    camera = spec.body("robot0:gripper_link").add_camera(name="wrist", pos=WRIST_CAMERA["pos"])
    camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    camera.alt.xyaxes = WRIST_CAMERA["xyaxes"]
    camera.fovy = WRIST_CAMERA["fovy"]
    return spec.compile()
