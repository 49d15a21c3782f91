"""The cables of the simulated cell: what each rod is made of (no MuJoCo here: names for the command lines).

:class:`CableMaterial` is the physics world's cable (sim_serial.physics_cell builds its rod from it);
:data:`CABLES` are the deliverable's cables, :func:`cable_material` one of them with some values given
instead of its own. Units: metres, pascals, kg/m^3.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .errors import DeviceConfigError


@dataclass(frozen=True)
class CableMaterial:
    """What the rod is made of. The defaults are this simulation's assumptions for a 2.5 mm insulated wire.

    ``bending_modulus_pa`` is the Young's modulus of a solid rod of the cable's diameter with the
    cable's bending stiffness (1e8 Pa: EI = 1.9e-4 N m^2 for 2.5 mm, a stranded PVC wire that
    holds its shape over a few centimetres but sags over half a metre); twisting as a rubbery
    jacket (1/3 of it); ``density_kg_m3`` gives 12 g per metre at 2.5 mm (copper and PVC);
    ``friction`` against the silicone pads (dry silicone on PVC grips: 1.0).
    """

    diameter_m: float = 0.0025
    bending_modulus_pa: float = 1.0e8
    twisting_modulus_pa: float = 3.3e7
    density_kg_m3: float = 2450.0
    friction: float = 1.0

    def validated(self) -> CableMaterial:
        for name, value, low, high in (
            ("diameter_m", self.diameter_m, 0.0005, 0.01),
            ("bending_modulus_pa", self.bending_modulus_pa, 1e5, 1e11),
            ("twisting_modulus_pa", self.twisting_modulus_pa, 1e4, 1e11),
            ("density_kg_m3", self.density_kg_m3, 100.0, 20000.0),
            ("friction", self.friction, 0.05, 3.0),
        ):
            if not low <= value <= high:
                raise DeviceConfigError(name, f"{value} is outside {low}..{high}")
        return self


# The deliverable's cables. Only their diameters come from its text (Section 3.6: the grasp experiment's
# 2.5 mm cable; Figures 21 and 22: wire 3, 3.5 mm, and wire 4, 1 mm); the captions of Figures 19 and
# 20 (wires 1 and 2) are not in the text, so those two are not presets. Stiffness, density and
# friction are CableMaterial's assumptions for all three (one insulated stranded wire, scaled): the
# bending stiffness EI grows as the diameter to the fourth power.
CABLES: dict[str, CableMaterial] = {
    "figure_25": CableMaterial(diameter_m=0.0025),
    "wire_3": CableMaterial(diameter_m=0.0035),
    "wire_4": CableMaterial(diameter_m=0.001),
}


def cable_material(
    preset: str, diameter_m: float = 0.0, bending_modulus_pa: float = 0.0, friction: float = 0.0
) -> CableMaterial:
    """The preset's material with the values given instead of its own (0: the preset's); validated."""
    if preset not in CABLES:
        raise DeviceConfigError("cable", f"'{preset}' is none of {', '.join(CABLES)}")
    material = CABLES[preset]
    if diameter_m:
        material = dataclasses.replace(material, diameter_m=diameter_m)
    if bending_modulus_pa:
        material = dataclasses.replace(
            material, bending_modulus_pa=bending_modulus_pa, twisting_modulus_pa=bending_modulus_pa / 3.0
        )
    if friction:
        material = dataclasses.replace(material, friction=friction)
    return material.validated()
