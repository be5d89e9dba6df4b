"""Ports of the Contact component: RG2 fingers against the target's grasp bar, penalty contact then friction grasp."""
from __future__ import annotations

from interfaces.ports import Component, Port, load_set, param, real

_SET = load_set("contact.json")
_Q0 = [0.0, 0.0, 0.0, 1.0]

CONTACT = Component(
    name="Contact",
    description="Contact between the gripper fingers and the grasp fixture: penalty contact of pads and palm with the "
                "bar before closure; after the grasp a stiff damped coupling whose wrench is capped by friction times "
                "grip force (slip beyond); equal and opposite wrenches on the TCP (about E) and fixture (about G), in H",
    default_step=1e-3,
    ports=tuple(param(_SET, n) for n in _SET if not n.startswith("_")) + (
        real("p_H_E", "input", 3, "m", "H", description="gripper TCP position"),
        real("quat_H_E", "input", 4, "1", "H", start=_Q0, description="gripper attitude [x,y,z,w]"),
        real("v_E_H", "input", 6, "m/s, rad/s", "H", description="TCP twist: point velocity, angular velocity"),
        real("p_H_G", "input", 3, "m", "H", description="grasp fixture position"),
        real("quat_H_G", "input", 4, "1", "H", start=_Q0, description="grasp fixture attitude [x,y,z,w]"),
        real("v_G_H", "input", 6, "m/s, rad/s", "H", description="fixture twist: point velocity, angular velocity"),
        real("width", "input", 1, "m", start=0.11, description="finger opening (from RG2)"),
        real("grip_force", "input", 1, "N", description="grip force (from RG2)"),
        Port("grasped", "input", "Boolean", description="grasp detected (from RG2)"),
        real("wrench_E", "output", 6, "N, N m", "H", description="wrench on the gripper [force, torque about E]"),
        real("wrench_G", "output", 6, "N, N m", "H", description="wrench on the fixture [force, torque about G]"),
        real("object_width", "output", 1, "m", description="bar diameter when the bar is between the pads, else 0"),
        Port("in_contact", "output", "Boolean", description="any contact force (penalty or grasp)"),
        Port("engaged", "output", "Boolean", description="the grasp coupling holds the fixture"),
        Port("slipping", "output", "Boolean", description="the coupling wrench is at its friction cap"),
        real("energy_dissipated", "output", 1, "J",
             description="energy taken out by damping and slip since t0, by the contact's own ledger (its wrench "
                         "times the relative twist at each step)"),
        real("energy_port_dissipated", "output", 1, "J",
             description="the same by the bodies' ledger: the wrench in force over each step (ours, applied one step "
                         "after we output it) times the relative motion over that step, less the stored energy"),
        real("energy_injected", "output", 1, "J",
             description="energy the sample-and-hold and delay of the loop add: own ledger minus bodies' ledger "
                         "(positive: the co-simulation makes the contact less dissipative than modelled)"),
        real("energy_stored", "output", 1, "J", description="potential energy in the contact springs now"),
        real("peak_force", "output", 1, "N", description="largest contact force magnitude since t0 (every step)"),
        real("peak_torque", "output", 1, "N m", description="largest contact torque about E since t0 (every step)"),
    ),
)
