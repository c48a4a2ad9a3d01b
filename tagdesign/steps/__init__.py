"""Build steps: one module each, exposing ``STEP = BuildStep(...)`` (see :mod:`tagdesign.build`)."""
