"""Baseline controllers for the crane environments (``agents.baselines``), their rate plans and the
actuator-limited lower bound (``agents.planning``), and one evaluation loop (``agents.evaluate``)."""
