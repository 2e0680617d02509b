"""What a simulated flight flies: the scenario file's sections, their parameters, the maneuvers.

``config`` reads and checks the ``[uav]``, ``[controller]``, ``[sensors]``, ``[sim]`` and
``[[maneuver]]`` sections (next to the shared ``[arm]``) into a ``Scenario``; ``params`` holds
every default, stated once; ``maneuvers`` the timed moves, payload events and excitation.
"""
