"""Kinematics of the lab through pinocchio on the generated URDF: configuration layout, FK for one or many samples."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from twin.scene import Scene, load_scene
from twin.urdf import Robot, lab_robot, urdf_text

# The lab configuration as the preview and the replay see it: rail_s (m), UR5e q1..q6 (rad), UR10 q1..q6 (rad).
CONFIG_JOINTS = ("rail_s",) + tuple(f"ur5e_joint{i}" for i in range(1, 7)) + tuple(f"ur10_joint{i}" for i in range(1, 7))
UR5E = slice(1, 7)
UR10 = slice(7, 13)


@dataclass(eq=False)
class LabKinematics:
    """The pinocchio model of the lab (both robots under frame L) and the map from lab configurations to its q."""

    scene: Scene
    robot: Robot
    urdf: str
    model: pin.Model
    q_index: np.ndarray        # q[q_index[k]] = config[k] for CONFIG_JOINTS[k]
    joint_kind: tuple          # per pinocchio joint: "universe", "RX".."RZ", "PX".."PZ"

    def q(self, config: np.ndarray) -> np.ndarray:
        """Pinocchio configuration(s) (..., nq) from lab configuration(s) (..., 13)."""
        config = np.asarray(config, float)
        out = np.zeros(config.shape[:-1] + (self.model.nq,))
        out[..., self.q_index] = config
        return out

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise KeyError(f"no frame {name!r} in the lab model")
        return self.model.getFrameId(name)

    # --- one configuration, through pinocchio --------------------------------------------------------------
    def frame_pose(self, config: np.ndarray, frame: str) -> np.ndarray:
        """4x4 pose in L of a frame (link name) at one configuration (pinocchio forwardKinematics)."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, self.q(config))
        return data.oMf[self.frame_id(frame)].homogeneous

    # --- many configurations, vectorised over the same model -----------------------------------------------
    def joint_placements(self, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """oMi for every joint at every configuration: rotations (N, njoints, 3, 3), translations (N, njoints, 3).

        The same recursion as pinocchio's forwardKinematics (oMi = oMparent * jointPlacement * M_joint(q)) written over
        numpy arrays so that 30,000 samples take milliseconds; tests check it against pinocchio.
        """
        Q = self.q(np.atleast_2d(configs))
        N, m = Q.shape[0], self.model
        R = np.empty((N, m.njoints, 3, 3))
        p = np.empty((N, m.njoints, 3))
        R[:, 0] = np.eye(3)
        p[:, 0] = 0.0
        for j in range(1, m.njoints):
            par = m.parents[j]
            Mp = m.jointPlacements[j]
            Rpar = R[:, par] @ Mp.rotation                      # (N, 3, 3)
            ppar = p[:, par] + R[:, par] @ Mp.translation        # (N, 3)
            kind = self.joint_kind[j]
            qj = Q[:, m.idx_qs[j]]
            if kind[0] == "R":
                c, s = np.cos(qj), np.sin(qj)
                Rj = np.zeros((N, 3, 3))
                a = "XYZ".index(kind[1])
                i1, i2 = [k for k in range(3) if k != a]
                Rj[:, a, a] = 1.0
                Rj[:, i1, i1] = c
                Rj[:, i2, i2] = c
                Rj[:, i1, i2] = -s if a != 1 else s
                Rj[:, i2, i1] = s if a != 1 else -s
                R[:, j] = Rpar @ Rj
                p[:, j] = ppar
            else:  # prismatic along a local axis
                axis = np.zeros(3)
                axis[("X", "Y", "Z").index(kind[1])] = 1.0
                R[:, j] = Rpar
                p[:, j] = ppar + qj[:, None] * (Rpar @ axis)
        return R, p

    def frame_placements(self, configs: np.ndarray, frames: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """Poses in L of named frames at every configuration: rotations (N, F, 3, 3), translations (N, F, 3)."""
        R, p = self.joint_placements(configs)
        ids = [self.frame_id(f) for f in frames]
        Rf = np.empty((R.shape[0], len(ids), 3, 3))
        pf = np.empty((R.shape[0], len(ids), 3))
        for k, fid in enumerate(ids):
            fr = self.model.frames[fid]
            j = fr.parentJoint
            Rf[:, k] = R[:, j] @ fr.placement.rotation
            pf[:, k] = p[:, j] + R[:, j] @ fr.placement.translation
        return Rf, pf


def _joint_kind(jm) -> str:
    name = jm.shortname()
    if name == "JointModelFreeFlyer" or not name.startswith("JointModel"):
        raise ValueError(f"unsupported joint {name}")
    k = name[len("JointModel"):]
    if k not in ("RX", "RY", "RZ", "PX", "PY", "PZ"):
        raise ValueError(f"unsupported joint {name}: the lab URDF has revolute and prismatic joints on frame axes only")
    return k


def build_kinematics(scene: Scene | None = None) -> LabKinematics:
    """The lab model: URDF text written from the DH figures, parsed by pinocchio."""
    scene = scene or load_scene()
    robot = lab_robot(scene)
    text = urdf_text(robot)
    model = pin.buildModelFromXML(text)
    q_index = np.array([model.idx_qs[model.getJointId(n)] for n in CONFIG_JOINTS])
    kinds = ("universe",) + tuple(_joint_kind(model.joints[j]) for j in range(1, model.njoints))
    return LabKinematics(scene, robot, text, model, q_index, kinds)


@lru_cache(maxsize=1)
def default_kinematics() -> LabKinematics:
    """The lab model for the default scene files, built once per process."""
    return build_kinematics()
