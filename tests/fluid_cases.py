"""Relative permeability models and helpers shared by the fluids and verification tests."""

from resim.fluids.relperm import CoreyRelPerm, TableRelPerm

MU_W, MU_O = 1e-3, 5e-3  # Pa s


def corey():
    return CoreyRelPerm(swc=0.2, sor=0.15, nw=2.5, no=1.8, krw_max=0.6, kro_max=0.9)


def table():
    return TableRelPerm(sw=[0.1, 0.3, 0.5, 0.8, 0.9], krw=[0.0, 0.05, 0.2, 0.6, 0.6],
                        kro=[1.0, 0.5, 0.2, 0.0, 0.0])


def central_difference(function, sw, step=1e-6):
    return (function(sw + step) - function(sw - step)) / (2 * step)
