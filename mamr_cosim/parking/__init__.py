"""The parking layer: this robot's loop on top of a co-simulation core that knows no robot.

- :mod:`~mamr_cosim.parking.roles`: the roles (plant, controller, sensor) and their connections;
- :mod:`~mamr_cosim.parking.unit_spec`: the one parser from a unit spec (``model``, an ``.fmu``,
  a serial port, ``pil``, ``replay:LOG``) to a unit;
- :mod:`~mamr_cosim.parking.model_units`: the in-process model units ``"model"`` stands for;
- :mod:`~mamr_cosim.parking.system`: a system description (units, parameters, connections, stepping);
- :mod:`~mamr_cosim.parking.manoeuvre` and :mod:`~mamr_cosim.parking.scenarios`: one
  :class:`~mamr_cosim.parking.manoeuvre.Manoeuvre`, and the paper's named sets of them;
- :mod:`~mamr_cosim.parking.outcome`: one :class:`~mamr_cosim.parking.outcome.Outcome`, built by
  one observer (a sweep row is :meth:`~mamr_cosim.parking.outcome.Outcome.as_row`);
- :mod:`~mamr_cosim.parking.run`: the run function :func:`~mamr_cosim.parking.run.execute`;
- :mod:`~mamr_cosim.parking.schedule_unit`: the identification schedule in the controller slot.

It imports the core (:mod:`mamr_cosim.cosim`), the FMU builder and the model; the HIL
layer, the studies, the Python API and the command line import it, never the other way.
"""
