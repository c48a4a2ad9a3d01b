"""Pixel array: grid, cross-polarized patch, CE3520K3 switch, beams through the lens, board CAD and fabrication files, sweeps (SI units inside)."""
