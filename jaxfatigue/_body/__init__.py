"""The operator's body: anthropometry, kinematics (and reach), dynamics, fast torques,
strength, range of motion."""
