"""Lab device models as plain Python: UR5e/UR10 servoJ arms, rail, Hex-E, RealSense D415, ZED, Sun lamp."""
