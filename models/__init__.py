"""Physics and control as plain Python, no FMI: orbit, chaser, target, control, devices."""
