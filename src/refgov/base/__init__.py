"""The base layer: errors, constants, named options, optional extras, interruption handling,
progress bars and resource caps.

Every other layer may import it; it imports nothing of refgov outside itself (the layering is
checked by ``tests/test_layers.py``).
"""
