"""Lens: equations 12-13 of the DragonFly paper, thick-lens optics, ray trace, materials and CAD (SI units inside, CAD in mm)."""
