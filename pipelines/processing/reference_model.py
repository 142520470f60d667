"""The reference model's thigh, shank and foot, read from its .osim file (plain XML, so the
pipeline needs no OpenSim): masses, centres of mass, inertias and joint centres, in the frames
the leg model uses (origin at the proximal joint centre, axes aligned in the neutral pose)."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from model.leg import Segment
from pipelines.processing import pipeline_settings


@dataclass(frozen=True)
class ReferenceLeg:
    total_mass: float          # kg, the whole reference model
    thigh: Segment
    shank: Segment
    foot: Segment              # talus + calcaneus + toes, in the talus frame (ankle centre)
    knee: np.ndarray           # knee centre in the thigh (femur) frame, m
    ankle: np.ndarray          # ankle centre in the shank frame (from the knee centre), m
    mtp: np.ndarray            # first metatarsophalangeal joint in the foot frame, m


def _vec(el) -> np.ndarray:
    return np.array([float(v) for v in el.text.split()])


@lru_cache(maxsize=None)
def load_reference_leg(path: Path = pipeline_settings.REFERENCE_MODEL) -> ReferenceLeg:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: reference model not found; it ships in the "
                                "repository as reference_data/models/ (or set REFERENCE_DATA)")
    root = ET.parse(path).getroot()
    bodies = {b.get("name"): b for b in root.iter("Body")}
    joints = {j.get("name"): j for j in root.iter() if j.tag.endswith("Joint") and j.get("name")}

    def offsets(joint: str) -> tuple[np.ndarray, np.ndarray]:
        """Joint centre in the parent body and in the child body."""
        frames = list(joints[joint].find("frames"))
        return _vec(frames[0].find("translation")), _vec(frames[1].find("translation"))

    def body(name: str) -> tuple[float, np.ndarray, np.ndarray]:
        b = bodies[name]
        return float(b.find("mass").text), _vec(b.find("mass_center")), _vec(b.find("inertia"))[:3]

    total = sum(float(b.find("mass").text) for b in bodies.values())
    knee_in_femur, knee_in_tibia = offsets("walker_knee_r")
    ankle_in_tibia, _ = offsets("ankle_r")
    sub_in_talus, _ = offsets("subtalar_r")
    mtp_in_calcn, _ = offsets("mtp_r")
    m_f, c_f, I_f = body(pipeline_settings.THIGH_BODY)
    m_t, c_t, I_t = body(pipeline_settings.SHANK_BODY)
    # shank frame: origin at the knee centre
    shank = Segment("shank", m_t, tuple(c_t - knee_in_tibia), tuple(I_t))
    # foot: the three bodies at zero subtalar and mtp angles, in the talus frame
    parts = []
    for name, origin in (("talus_r", np.zeros(3)), ("calcn_r", sub_in_talus),
                         ("toes_r", sub_in_talus + mtp_in_calcn)):
        m, c, I = body(name)
        parts.append((m, origin + c, I))
    m_foot = sum(m for m, _, _ in parts)
    com = sum(m * c for m, c, _ in parts) / m_foot
    I = sum(I + m * (np.dot(c - com, c - com) - (c - com) ** 2) for m, c, I in parts)
    return ReferenceLeg(total_mass=total, thigh=Segment("thigh", m_f, tuple(c_f), tuple(I_f)),
                        shank=shank, foot=Segment("foot", m_foot, tuple(com), tuple(I)),
                        knee=knee_in_femur, ankle=ankle_in_tibia - knee_in_tibia,
                        mtp=sub_in_talus + mtp_in_calcn)
