"""Firmware configuration: radar chirp profiles, LTC6906 oscillator settings, frequency plans and exports (SI units inside)."""
