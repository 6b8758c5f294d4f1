"""The four blocks of the closed loop, each a ``control.NonlinearIOSystem``.

Each block has a module with its frozen parameter dataclass, its pure
update/output functions on plain numpy arrays (so they can be unit-tested
without simulating and reused by a compiled engine), and a factory that wraps
them as a named python-control system. Shared mathematics (kinematics,
actuator map, constraint mapping, RBF layer) lives in its own module.
"""
