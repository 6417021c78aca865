"""Real-time scenarios for tests of counters and reports (imported as ``helpers.realtime``).

A real-time test of the code must not depend on the machine's idle time. The paper's helix from the ground,
with commands held for many periods (seen: 115 held under two CPU hogs), diverged (t = 0.98 s and 4.5 s,
issue 22) and the run ended with exit 3 before any counter was checked. :data:`RT_HOVER` survives held
commands: hover where the vehicle starts (at rest at the origin; the paper's disturbances start at 10 s),
the command filter from the first command. A test that is about the control law, or about what the
watchdog commands (hover speeds), keeps the helix.
"""

RT_HOVER = {"command_filter.start": "command", "trajectory.kind": "hover", "trajectory.center": [0.0, 0.0, 0.0]}
"""The controller's overrides (``extra_params={'controller': RT_HOVER}``)."""
