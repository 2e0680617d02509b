"""Simulator: planar pymunk + numeric UAV, MRS-style control pipeline, virtual XL-320 servos.

``scenario`` (what is flown), ``physics`` (the plant), ``control`` (the flight controller),
``servos`` (the virtual XL-320s), ``flight`` (one flight in one process: the world, physics-
only flights), ``wholestack`` (native firmware + daemon + world in lockstep), ``experiments``
(``uavarm compare`` and ``uavarm limits``). docs/simulator.md maps the modules.
"""
