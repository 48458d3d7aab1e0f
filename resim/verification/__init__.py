"""Verification of the meshless pressure schemes against Lukyanov & Vuik (2017), Section 5."""
