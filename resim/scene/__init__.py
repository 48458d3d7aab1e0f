"""The scene layer: scene and model files read into a validated case, SI inside.

Owns units (``units``: pint with the reservoir spellings), checked reading of TOML values
(``toml_values``), the case dataclasses and their one ``validate()`` (``case``; its wells and boundary faces
in ``sources``), the scene
reader (``reader``) and the generic reader of effect sections (``effect_sections``), the
reservoir model with its particle recipe (``model``) and rock property fields
(``property_fields``).

May import :mod:`resim.effects` (effect names, parameter schemas), :mod:`resim.fluids`
(the case holds the fluids' own objects), :mod:`resim.pressure` and :mod:`resim.meshless`
(scheme and solver names, cloud generators) and :mod:`resim.constants`.
"""
