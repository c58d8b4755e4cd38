"""The fitted values as a ``[plant]`` section of a parameter file (``--params``)."""


def plant_toml(result, sources=()):
    """A ``[plant]`` section with the fitted values (and the fixed ones not at their defaults).

    Parameters
    ----------
    result : CalibrationResult
    sources : sequence of str, optional
        What was fitted from (written as a comment).

    Returns
    -------
    str
        TOML text usable with ``--params``.
    """
    lines = ["# plant parameters fitted by mamr-cosim calibrate"]
    for s in sources:
        lines.append(f"# from {s}")
    lines.append("[plant]")
    for p in result.parameters:
        lines.append(f"{p.name} = {p.value!r}  # +- {p.half_width:.3g} (95 %), started at {p.initial!r}")
    for k, v in result.fixed.items():
        value = repr(v) if isinstance(v, str) else repr(float(v))
        lines.append(f"{k} = {value}  # not fitted")
    return "\n".join(lines) + "\n"
