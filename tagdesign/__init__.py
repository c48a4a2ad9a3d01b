"""tagdesign: design, build and verify DragonFly-style lens mmWave backscatter tags.

The ``tagdesign`` package holds the design file, the build pipeline, the link budget, bench
verification, reports and the command line. It sits on top of ``lens`` <- ``pixel_array`` and
``firmware_config`` <- ``localizer``.
"""

__version__ = "0.1.0"
