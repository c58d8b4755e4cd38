"""The roles of the parking loop and how they are connected.

A parking system fills three roles: the ``plant`` (the robot: drive force and two brakes
in, pose out), the ``controller`` (the pose in, the commands out) and, optionally, a
motion-capture ``sensor`` between the plant's pose and the controller.  A role is the name
of a unit in the system; what fills it (an FMU, the in-process model, the robot on a serial
port) is a unit spec (:mod:`mamr_cosim.parking.unit_spec`).
"""

from ..fmu.build import ROLES as FMU_OF_ROLE

PLANT = "plant"
CONTROLLER = "controller"
SENSOR = "sensor"
#: every role, and the FMU that fills it by default (``MamrPlant``, ``SmcController``, ``MocapSensor``)
ROLES = {role: FMU_OF_ROLE[role] for role in (PLANT, CONTROLLER, SENSOR)}

#: the paper's loop: the pose to the controller, the drive force and the brakes to the plant
CONNECTIONS = (
    "plant.x -> controller.x",
    "plant.y -> controller.y",
    "plant.theta -> controller.theta",
    "controller.F_d -> plant.F_d",
    "controller.brake_1 -> plant.brake_1",
    "controller.brake_2 -> plant.brake_2",
)
#: the controller reacts to the pose at t_k, then the plant moves
ORDER = (CONTROLLER, PLANT)
#: the output that ends a parking run: the controller has parked the robot
STOP_WHEN = "controller.parked"
#: the loop with a motion-capture sensor between the plant's pose and the controller
SENSED_CONNECTIONS = (
    "plant.x -> sensor.x_true", "plant.y -> sensor.y_true", "plant.theta -> sensor.theta_true",
    "sensor.x -> controller.x", "sensor.y -> controller.y", "sensor.theta -> controller.theta",
    "controller.F_d -> plant.F_d", "controller.brake_1 -> plant.brake_1",
    "controller.brake_2 -> plant.brake_2",
)
#: the sensor samples the pose at t_k, the controller reacts, the plant moves
SENSED_ORDER = (SENSOR, CONTROLLER, PLANT)
