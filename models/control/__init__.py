"""The capture controller: CasADi prediction model, two-layer MPC, gripper logic, impedance, PD stow, supervisor."""
