"""Small scenes for the effect tests, built from dicts (no files)."""

import copy

from resim.scene.model import read_model
from resim.scene.reader import read_case

COREY = {"model": "corey", "swc": 0.1, "sor": 0.1, "nw": 2, "no": 2}
GRAVITY = {"water_density": "1000 kg/m3", "oil_density": "700 kg/m3"}
BROOKS_COREY = {"model": "brooks-corey", "entry_pressure": "0.1 bar", "pore_size_index": 2.0}


def box_model(upper, permeability=None, porosity=0.2):
    """A box [0, upper] model (2D with 1 m thickness, or 3D)."""
    geometry = {"lower": [0] * len(upper), "upper": list(upper)}
    if len(upper) == 2:
        geometry["thickness"] = "1 m"
    rock = {"porosity": porosity,
            "permeability": permeability or {"type": "constant", "value": "500 mD"}}
    return read_model({"geometry": geometry, "rock": rock})


def scene(effects, spacing, end="10 day", report="5 day", **sections):
    """A scene dict with the given effects and sections (deep-copied defaults)."""
    data = {"model": "in-memory", "effects": list(effects), "relperm": dict(COREY),
            "fluid": {"water": {"viscosity": "1 cP"}, "oil": {"viscosity": "2 cP"}},
            "schedule": {"end": end, "report_every": report},
            "particles": {"spacing": spacing}, "initial": {"water_saturation": 0.1}}
    if "gravity" in effects:
        data["gravity"] = dict(GRAVITY)
    if "capillarity" in effects:
        data["capillarity"] = dict(BROOKS_COREY)
    for key, value in sections.items():
        data[key] = copy.deepcopy(value)
    return data


def case_of(model, data):
    return read_case(data, model)


def effect(setup, name):
    """The built effect ``name`` of a set-up (tests look inside effects; the simulator never
    asks for one by name)."""
    return next(e for e in setup.effects.effects if e.name == name)
