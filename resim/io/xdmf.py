"""XDMF 3 temporal collections of vertex clouds whose arrays are in one HDF5 file: the "xdmf"
format of :mod:`resim.io.export`.

Each time is a uniform grid of ``Polyvertex`` cells (``NodesPerElement="1"``, which XDMF
readers require of a polyvertex and meshio's own time-series writer leaves out) that names
the shared geometry and topology datasets directly, without XInclude, and its point
attributes ``/<group>/<name>/<record>``; static attributes are one dataset
``/<group>/static/<name>`` named by every step.
"""

import json
import os
from xml.etree import ElementTree

import h5py
import numpy as np

XDMF_TYPES = {"f": "Float", "i": "Int", "u": "UInt"}


def write_xdmf(output, wells_path, days, particles, wells, marker):
    """Write ``output`` (.xdmf), ``wells_path`` (.xdmf, if ``wells``) and their HDF5 file
    ``output.with_suffix(".h5")``; returns the paths written.

    days (T,) [d]; particles: (points (N, 3) [m], static {name: (N,)}, fields
    {name: (T, N)}); wells: (points (W, 3) [m], names (W,), static {name: (W,)}, fields
    {name: (T, W)}) or None; marker: text identifying the writer in every file.
    """
    h5_path = output.with_suffix(".h5")
    groups = {"particles": (particles[0], particles[1], particles[2])}
    if wells is not None:
        groups["wells"] = (wells[0], wells[2], wells[3])
    temporary = h5_path.with_name(h5_path.name + ".tmp")
    with h5py.File(temporary, "w") as f:
        f.attrs["written_by"] = marker
        for group, (points, static, fields) in groups.items():
            f[f"{group}/geometry"] = points
            f[f"{group}/topology"] = np.arange(points.shape[0], dtype=np.int64).reshape(-1, 1)
            for name, values in static.items():
                f[f"{group}/static/{name}"] = values
            for name, values in fields.items():
                for k in range(len(days)):
                    f[f"{group}/{name}/{k:04d}"] = values[k]
    os.replace(temporary, h5_path)
    paths = [output]
    _write_collection(output, h5_path.name, "particles", days, groups["particles"], marker)
    if wells is not None:
        _write_collection(wells_path, h5_path.name, "wells", days, groups["wells"], marker,
                          info={"well_names": json.dumps(list(wells[1]))})
        paths.append(wells_path)
    return paths + [h5_path]


def _write_collection(path, h5_name, group, days, arrays, marker, info=None):
    points, static, fields = arrays
    root = ElementTree.Element("Xdmf", Version="3.0")
    domain = ElementTree.SubElement(root, "Domain")
    for name, value in (info or {}).items():
        ElementTree.SubElement(domain, "Information", Name=name, Value=value)
    collection = ElementTree.SubElement(domain, "Grid", Name=group, GridType="Collection",
                                        CollectionType="Temporal")
    n_points = points.shape[0]
    for k, day in enumerate(days):
        grid = ElementTree.SubElement(collection, "Grid", Name=group, GridType="Uniform")
        ElementTree.SubElement(grid, "Time", Value=repr(float(day)))
        topology = ElementTree.SubElement(grid, "Topology", TopologyType="Polyvertex",
                                          NumberOfElements=str(n_points), NodesPerElement="1")
        _item(topology, h5_name, f"/{group}/topology", (n_points, 1), np.dtype(np.int64))
        geometry = ElementTree.SubElement(grid, "Geometry", GeometryType="XYZ")
        _item(geometry, h5_name, f"/{group}/geometry", points.shape, points.dtype)
        named = [(name, f"/{group}/static/{name}", values) for name, values in static.items()]
        named += [(name, f"/{group}/{name}/{k:04d}", values[k]) for name, values in
                  fields.items()]
        for name, dataset, values in named:
            attribute = ElementTree.SubElement(grid, "Attribute", Name=name,
                                               AttributeType="Scalar", Center="Node")
            _item(attribute, h5_name, dataset, np.shape(values), np.asarray(values).dtype)
    ElementTree.indent(root)
    text = (f'<?xml version="1.0"?>\n<!-- {marker}: the {group} of a resim run; Time = days '
            f"since the start -->\n{ElementTree.tostring(root, encoding='unicode')}\n")
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def _item(parent, h5_name, dataset, shape, dtype):
    item = ElementTree.SubElement(parent, "DataItem", Dimensions=" ".join(map(str, shape)),
                                  DataType=XDMF_TYPES[dtype.kind],
                                  Precision=str(dtype.itemsize), Format="HDF")
    item.text = f"{h5_name}:{dataset}"
