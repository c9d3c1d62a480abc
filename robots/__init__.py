"""Robot descriptions, the MuJoCo plant (truth) and the Pinocchio nominal model (the controller's belief).

>>> import robots
>>> robot = robots.load("iiwa7")
>>> plant = robots.Plant(robot)                                # MuJoCo, friction, encoders
>>> model = robots.NominalModel(robot).perturbed(0.2, seed=0)  # Pinocchio, ±20 %, no friction
>>> elastic = robots.ElasticPlant(robot)                       # the same links on joint springs (sidecar K)
>>> arm = robots.load("path/to/vendor_arm.urdf", ee_frame="tcp", lock={"finger_joint1": 0.02})
"""
from robots.elastic import ElasticParams, ElasticPlant
from robots.friction import FrictionKernel, friction_torque
from robots.inertia import consistency_violations, is_physically_consistent
from robots.nominal import NominalModel
from robots.plant import Plant
from robots.robot import DESCRIPTIONS, SHIPPED, SIDECAR_EXTRAS, FrictionParams, Robot, from_description, from_sidecar, load
from robots.urdf import DescriptionNotice

__all__ = [
    "Robot", "FrictionParams", "load", "from_description", "from_sidecar", "SIDECAR_EXTRAS", "SHIPPED", "DESCRIPTIONS", "DescriptionNotice",
    "NominalModel", "Plant", "ElasticPlant", "ElasticParams", "FrictionKernel", "friction_torque",
    "consistency_violations", "is_physically_consistent",
]
