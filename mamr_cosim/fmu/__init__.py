"""Building the FMUs: packing the wrappers and the model package, and what a non-Python host needs."""
