"""pythonfmu wrappers of the MAMR model; `build_fmu.py` packs them into FMUs."""
