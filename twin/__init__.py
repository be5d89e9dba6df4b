"""The digital twin of the lab: scene, kinematics, collision checks, lighting, replay, reports."""
