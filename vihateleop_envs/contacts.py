"""Contact queries between the hands and task objects: per-finger normal forces, touching tests.

With the scene's elliptic friction cones, a contact's first constraint row (`efc_address`) holds
its normal force (N), which is what `mj_contactForce` returns first; reading `efc_force` directly
does all contacts at once.
"""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from vihateleop_envs.robot import ArmHand

FINGERS: tuple[str, ...] = ("th", "if", "mf", "rf")
"""Finger order of `FingerForces`: thumb, index, middle, ring."""

_FINGER_BODY_PREFIX = {"th": ("th_",), "if": ("if_",), "mf": ("mf_",), "rf": ("rf_",)}


class FingerForces:
    """Normal force each finger of each hand applies to a set of bodies."""

    def __init__(self, model: mujoco.MjModel, robots: Sequence[ArmHand]):
        self._model = model
        self.robots = tuple(robots)
        # finger_of_body[b] = index into (hand * 4 + finger), -1 for the palm and non-hand bodies.
        self.finger_of_body = np.full(model.nbody, -1, np.int64)
        self.hand_of_body = np.full(model.nbody, -1, np.int64)
        for h, robot in enumerate(self.robots):
            for body in robot.body_ids:
                name = model.body(int(body)).name.split("/", 1)[-1]
                for f, finger in enumerate(FINGERS):
                    if name.startswith(_FINGER_BODY_PREFIX[finger]):
                        self.finger_of_body[body] = h * len(FINGERS) + f
                if name == "palm" or self.finger_of_body[body] >= 0:
                    self.hand_of_body[body] = h

    def body_mask(self, bodies: np.ndarray) -> np.ndarray:
        """(nbody,) bool mask of `bodies`, the form the queries below take for speed."""
        mask = np.zeros(self._model.nbody, bool)
        mask[np.asarray(bodies)] = True
        return mask

    def normal_forces(self, data: mujoco.MjData, object_mask: np.ndarray) -> np.ndarray:
        """(n_hands, 4) total normal force (N) of each finger on the bodies in `object_mask`."""
        out = np.zeros(len(self.robots) * len(FINGERS))
        ncon = data.ncon
        if ncon == 0:
            return out.reshape(len(self.robots), len(FINGERS))
        bodies = self._model.geom_bodyid[data.contact.geom[:ncon]]
        on_object = object_mask[bodies]
        if not on_object.any():
            return out.reshape(len(self.robots), len(FINGERS))
        finger = self.finger_of_body[bodies]
        pairs = (on_object[:, 0] & (finger[:, 1] >= 0)) | (on_object[:, 1] & (finger[:, 0] >= 0))
        idx = np.flatnonzero(pairs)
        if len(idx):
            adr = data.contact.efc_address[idx]
            valid = adr >= 0
            force = np.where(valid, data.efc_force[np.maximum(adr, 0)], 0.0)
            which = np.where(on_object[idx, 0], finger[idx, 1], finger[idx, 0])
            np.add.at(out, which, force)
        return out.reshape(len(self.robots), len(FINGERS))

    def touching_hands(self, data: mujoco.MjData, object_mask: np.ndarray) -> np.ndarray:
        """(n_hands,) bool: whether any part of each hand (palm or finger) touches the masked bodies."""
        out = np.zeros(len(self.robots), bool)
        ncon = data.ncon
        if ncon == 0:
            return out
        bodies = self._model.geom_bodyid[data.contact.geom[:ncon]]
        on_object = object_mask[bodies]
        hand = self.hand_of_body[bodies]
        for a, b in ((0, 1), (1, 0)):
            sel = on_object[:, a] & (hand[:, b] >= 0)
            out[hand[sel, b]] = True
        return out
