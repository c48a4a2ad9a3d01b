"""Localizer: capture files, FMCW simulator, DragonFly single-chirp 3D localization pipeline, serial link, baselines (SI units inside)."""
