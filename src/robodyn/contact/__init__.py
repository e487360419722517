"""Contact: collision geometry pairs and broad phase, soft contact laws, contact Jacobians.

    traj = robodyn.simulate(scene, None, duration=2.0, dt=1e-3, contact=robodyn.SoftContact(stiffness=1e5))
    traj = robodyn.simulate(scene, None, duration=2.0, dt=1e-3, contact=robodyn.RigidContact())  # exact Coulomb

The laws and solvers are explained, with their equations, on the documentation's contact page.
"""

from .advisor import ContactAdvice, advise
from .detection import Contacts, detect_contacts
from .jacobian import contact_frame, contact_jacobian, point_jacobian
from .rigid import ContactSolverWarning, LemkeWarning, PainleveWarning, RigidContact
from .soft import SoftContact, stable_step

__all__ = ["ContactAdvice", "ContactSolverWarning", "Contacts", "LemkeWarning", "PainleveWarning", "RigidContact", "SoftContact", "advise", "contact_frame", "contact_jacobian",
           "detect_contacts", "point_jacobian", "stable_step"]
