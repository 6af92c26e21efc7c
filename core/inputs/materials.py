"""Material classes and the drape properties the cloth simulation needs (docs/plybook.md, "Materials").

A ply's cloth is driven by three numbers: its areal weight (mass = areal weight × area), its bending
length ``c`` (cantilever test, ASTM D1388 / Peirce: ``B = W c³``) and how easily it shears in plane.
Carbon fibre is practically inextensible in every class. A plybook material names its ``class`` (the
fibre form, shared with the kinematic drape: ud, woven, satin, ncf); numbers it leaves out come from the
class default below, and the simulation report says which ones did.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class MaterialClass(Enum):
    UD_PREPREG = "ud_prepreg"
    WOVEN_PREPREG = "woven_prepreg"
    DRY_NCF = "dry_ncf"


@dataclass(frozen=True)
class ClassDefaults:
    """Representative values of a class, for plybooks that carry no measurement (see docs for sources)."""

    areal_weight_gsm: float  # whole ply (fibre + resin for prepreg)
    bending_length_mm: float  # Peirce bending length along the stiffer direction
    shear: float  # relative in-plane shear stiffness, 0 (scissors freely) .. 1 (as stiff as the fibres)
    tacky: bool  # prepreg sticks where it was pressed; dry fabric does not


DEFAULTS: dict[MaterialClass, ClassDefaults] = {
    # UD tape prepreg (e.g. T700/M21, AS4/8552, ~0.25 mm): stiff along the fibres, little in-plane shear
    MaterialClass.UD_PREPREG: ClassDefaults(
        areal_weight_gsm=440.0, bending_length_mm=90.0, shear=0.2, tacky=True
    ),
    # woven fabric prepreg (e.g. T300 5HS): softer in bending, shears by trellising
    MaterialClass.WOVEN_PREPREG: ClassDefaults(
        areal_weight_gsm=600.0, bending_length_mm=55.0, shear=0.05, tacky=True
    ),
    # dry non-crimp fabric (±45, stitched): floppy, shears easily, no tack
    MaterialClass.DRY_NCF: ClassDefaults(
        areal_weight_gsm=410.0, bending_length_mm=30.0, shear=0.05, tacky=False
    ),
}

CLASS_NAMES = tuple(c.value for c in MaterialClass)
#: the plybook's ``class`` (fibre form, core.drape.net.LOCKING_ANGLE_DEG) → the simulation's material class
FROM_PLYBOOK = {
    "ud": MaterialClass.UD_PREPREG,
    "woven": MaterialClass.WOVEN_PREPREG,
    "satin": MaterialClass.WOVEN_PREPREG,
    "ncf": MaterialClass.DRY_NCF,
}


@dataclass(frozen=True)
class Drape:
    """What the cloth of one material is made of, each number measured or its class default."""

    material: str
    material_class: MaterialClass
    areal_weight_gsm: float
    bending_length_mm: float
    shear: float
    tacky: bool
    defaulted: tuple[str, ...]  # the fields that came from the class default (the report names them)


def drape_of(material, where: str) -> Drape:
    """The drape properties of a plybook ``Material``: its own numbers, the class default for the rest.

    The class is required here (not for planning): without it the simulation could not know how the
    ply hangs, and guessing would make its verdicts untrustworthy.
    """
    from ..base.errors import InputError

    if not material.class_given or material.drape_class not in FROM_PLYBOOK:
        raise InputError(
            f"{where}: material {material.name!r} has no 'class' (one of {', '.join(FROM_PLYBOOK)}); "
            "the simulation needs it for the cloth's defaults"
        )
    klass = FROM_PLYBOOK[material.drape_class]
    d = DEFAULTS[klass]
    used = []
    gsm = material.areal_weight_gsm
    if not gsm > 0:
        gsm, _ = d.areal_weight_gsm, used.append("areal_weight_gsm")
    c = material.bending_length_mm
    if c is None:
        c, _ = d.bending_length_mm, used.append("bending_length_mm")
    shear = material.shear
    if shear is None:
        shear, _ = d.shear, used.append("shear")
    return Drape(
        material.name,
        klass,
        float(gsm),
        float(c),
        float(shear),
        d.tacky and not material.air_permeable,
        tuple(used),
    )


__all__ = ["MaterialClass", "ClassDefaults", "DEFAULTS", "CLASS_NAMES", "Drape", "FROM_PLYBOOK", "drape_of"]
