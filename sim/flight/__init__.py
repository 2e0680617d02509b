"""One flight in one process: the world in lockstep, its sensors, recorder, physics-only mode.

``world`` runs the physics, the virtual servos, the sensors and the MRS-style pipeline in
lockstep (the API the whole-stack runner drives); ``sensors`` the noisy, delayed estimate;
``recorder`` the 100 Hz log and error summary; ``physics_only`` flights without the firmware
(``goal_driver`` its stand-in, ``oracle`` the labelled ground-truth compensation).
"""
