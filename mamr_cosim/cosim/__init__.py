"""The co-simulation core: units, the FMI binding, the system description and the one execution."""
