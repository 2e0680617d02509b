"""The simulator's physics: pymunk in the vertical x-z plane, its own multibody model out of it.

``step`` is the whole 500 Hz step (rotors, servos, the numeric floating-base solve, pymunk,
integration), ``armdyn`` the multibody model of the arm under the UAV, ``planar`` the pymunk
space, ``rotation`` the small rotation helpers on plain floats everything uses.
"""
