"""Runtime code of the generated protocol modules: real sources, linted and type-checked.

``prelude.py`` is imported by the generated ``protocol/messages.py``; ``wire.hpp`` is copied
by ``uavarm.protocol.codegen`` next to the generated C++ header, which includes it. The
generators write only what the schema varies; everything that stays the same lives here.
"""
