"""Proximity properties of the rigid bodies that load a gel pad (indenters, plates, blocks)."""

from pydrake.geometry import AddContactMaterial, AddRigidHydroelasticProperties, ProximityProperties
from pydrake.multibody.plant import CoulombFriction


def rigid_hydroelastic_properties(mu: float, *, resolution_hint: float = 0.001,
                                  dissipation: float = 5.0) -> ProximityProperties:
    """Rigid hydroelastic with friction μ (static = dynamic), Hunt–Crossley ``dissipation`` (s/m),
    SAP relaxation time 0 (SAP adds the two bodies' values; the pad carries its own) and a rigid
    point-contact stiffness (1e8 N/m, for the cells of a distributed pad).

    ``resolution_hint`` (m) tessellates curved shapes and, for deformable contact, boxes too.
    """
    props = ProximityProperties()
    AddRigidHydroelasticProperties(resolution_hint, props)
    AddContactMaterial(dissipation=dissipation, friction=CoulombFriction(mu, mu), properties=props)
    props.AddProperty("material", "relaxation_time", 0.0)
    # Rigid for point contact too (a distributed gel pad's cells meet it in series).
    props.AddProperty("material", "point_contact_stiffness", 1.0e8)
    return props
