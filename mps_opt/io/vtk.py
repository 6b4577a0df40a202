"""Write particle snapshots as VTK XML files (.vtu, .pvd) that ParaView and meshio open.

Uses only numpy and the standard library; layout follows "VTK File Formats" (Kitware,
VTK User's Guide / docs.vtk.org), section "XML File Formats": UnstructuredGrid and Collection.
"""

from __future__ import annotations

import base64
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from typing import Union

import numpy as np
from numpy.typing import ArrayLike

from .atomic import write_atomic

PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["write_vtu", "write_pvd", "read_vtu"]

# numpy dtype -> VTK XML type name (all little-endian on disk).
_NUMPY_TO_VTK: dict[np.dtype, str] = {
    np.dtype("float64"): "Float64",
    np.dtype("float32"): "Float32",
    np.dtype("int64"): "Int64",
    np.dtype("int32"): "Int32",
    np.dtype("int16"): "Int16",
    np.dtype("int8"): "Int8",
    np.dtype("uint64"): "UInt64",
    np.dtype("uint32"): "UInt32",
    np.dtype("uint16"): "UInt16",
    np.dtype("uint8"): "UInt8",
}
_VTK_TO_NUMPY: dict[str, np.dtype] = {v: k for k, v in _NUMPY_TO_VTK.items()}

_HEADER_DTYPE = np.dtype("<u8")  # matches header_type="UInt64"
_VTK_VERTEX = 1


# --------------------------------------------------------------------------- encoding


def _encode_binary(values: np.ndarray) -> str:
    """Base64 of [UInt64 byte count][raw little-endian data] as one block (inline binary)."""
    data = np.ascontiguousarray(values, dtype=values.dtype.newbyteorder("<")).tobytes()
    header = np.array([len(data)], dtype=_HEADER_DTYPE).tobytes()
    return base64.b64encode(header + data).decode("ascii")


def _decode_binary(text: str, vtk_type: str, name: str) -> np.ndarray:
    """Inverse of _encode_binary: strip the UInt64 header and return a flat array."""
    raw = base64.b64decode("".join(text.split()))
    hsize = _HEADER_DTYPE.itemsize
    if len(raw) < hsize:
        raise ValueError(f"DataArray {name!r}: binary block shorter than its header")
    nbytes = int(np.frombuffer(raw[:hsize], dtype=_HEADER_DTYPE)[0])
    if len(raw) - hsize != nbytes:
        raise ValueError(
            f"DataArray {name!r}: header says {nbytes} bytes, found {len(raw) - hsize}"
        )
    dtype = _VTK_TO_NUMPY[vtk_type].newbyteorder("<")
    return np.frombuffer(raw[hsize:], dtype=dtype).astype(dtype.newbyteorder("="))


# --------------------------------------------------------------------------- validation


def _as_positions(positions: ArrayLike) -> np.ndarray:
    """Return positions as an (N, 3) float64 array, padding 2D input with z = 0."""
    pos = np.asarray(positions)
    if pos.dtype.kind not in "biuf":
        raise ValueError(f"positions: non-numeric dtype {pos.dtype}")
    if pos.ndim != 2 or pos.shape[1] not in (2, 3):
        raise ValueError(f"positions: expected shape (N, 2) or (N, 3), got {pos.shape}")
    return _pad_to_3(pos.astype(np.float64, copy=False))


def _pad_to_3(arr: np.ndarray) -> np.ndarray:
    """Pad an (N, 2) array with a zero third column; (N, 3) is returned unchanged."""
    if arr.shape[1] == 3:
        return arr
    return np.concatenate([arr, np.zeros((arr.shape[0], 1), dtype=arr.dtype)], axis=1)


def _as_field(name: object, values: ArrayLike, n: int) -> tuple[str, np.ndarray]:
    """Validate one point-data field; return (name, array of shape (N,) or (N, 3))."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"point_data: field name must be a non-empty str, got {name!r}")
    arr = np.asarray(values)
    if arr.dtype == np.bool_:
        arr = arr.astype(np.uint8)
    elif arr.dtype == np.float16:
        arr = arr.astype(np.float32)
    if arr.dtype.kind not in "iuf" or arr.dtype.newbyteorder("=") not in _NUMPY_TO_VTK:
        raise ValueError(f"point_data[{name!r}]: unsupported dtype {arr.dtype}")
    if arr.ndim not in (1, 2) or (arr.ndim == 2 and arr.shape[1] not in (2, 3)):
        raise ValueError(
            f"point_data[{name!r}]: expected shape (N,), (N, 2) or (N, 3), got {arr.shape}"
        )
    if arr.shape[0] != n:
        raise ValueError(
            f"point_data[{name!r}]: length {arr.shape[0]} does not match {n} positions"
        )
    arr = arr.astype(arr.dtype.newbyteorder("="), copy=False)
    return name, (_pad_to_3(arr) if arr.ndim == 2 else arr)


# --------------------------------------------------------------------------- XML building


def _data_array(parent: ET.Element, name: str, values: np.ndarray) -> ET.Element:
    """Append a binary-inline <DataArray> for values of shape (N,) or (N, k)."""
    ncomp = 1 if values.ndim == 1 else values.shape[1]
    elem = ET.SubElement(
        parent,
        "DataArray",
        type=_NUMPY_TO_VTK[values.dtype],
        Name=name,
        NumberOfComponents=str(ncomp),
        format="binary",
    )
    elem.text = _encode_binary(values)
    return elem


def _vtu_tree(pos: np.ndarray, fields: list[tuple[str, np.ndarray]]) -> ET.Element:
    """Build the UnstructuredGrid element tree: one VTK_VERTEX cell per particle."""
    n = pos.shape[0]
    root = ET.Element(
        "VTKFile",
        type="UnstructuredGrid",
        version="1.0",
        byte_order="LittleEndian",
        header_type="UInt64",
    )
    grid = ET.SubElement(root, "UnstructuredGrid")
    piece = ET.SubElement(grid, "Piece", NumberOfPoints=str(n), NumberOfCells=str(n))
    pdata = ET.SubElement(piece, "PointData")
    for name, values in fields:
        _data_array(pdata, name, values)
    ET.SubElement(piece, "CellData")
    _data_array(ET.SubElement(piece, "Points"), "Points", pos)
    cells = ET.SubElement(piece, "Cells")
    _data_array(cells, "connectivity", np.arange(n, dtype=np.int64))
    _data_array(cells, "offsets", np.arange(1, n + 1, dtype=np.int64))
    _data_array(cells, "types", np.full(n, _VTK_VERTEX, dtype=np.uint8))
    return root


def _serialize(root: ET.Element) -> bytes:
    """Pretty-printed UTF-8 XML with declaration (base64 text stays on one line)."""
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


# --------------------------------------------------------------------------- public API


def write_vtu(
    path: PathLike,
    positions: ArrayLike,
    point_data: Mapping[str, ArrayLike] | None = None,
) -> None:
    """Write particles as a .vtu of VTK_VERTEX cells with per-point fields.

    2D positions and 2-component vectors are padded to 3 so ParaView treats them as 3D.
    Bool fields are stored as UInt8. NaN values are written as-is.
    """
    pos = _as_positions(positions)
    fields = [_as_field(k, v, pos.shape[0]) for k, v in (point_data or {}).items()]
    write_atomic(path, _serialize(_vtu_tree(pos, fields)))


def write_pvd(path: PathLike, entries: Iterable[tuple[float, str]]) -> None:
    """Write a ParaView .pvd collection: one <DataSet> per (time, relative file), in order."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    for time, fname in entries:
        t = float(time)
        if not math.isfinite(t):
            raise ValueError(f"write_pvd: non-finite time {time!r} for file {fname!r}")
        ET.SubElement(
            coll, "DataSet", timestep=repr(t), group="", part="0", file=os.fspath(fname)
        )
    write_atomic(path, _serialize(root))


def read_vtu(path: PathLike) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read a file written by write_vtu; return (positions (N, 3), point_data dict).

    Vector fields come back as (N, 3) (padding kept); bool fields come back as uint8.
    """
    root = ET.parse(path).getroot()
    if root.get("type") != "UnstructuredGrid" or root.get("header_type") != "UInt64":
        raise ValueError(f"{path}: not an UInt64-header UnstructuredGrid VTKFile")
    piece = root.find("UnstructuredGrid/Piece")
    if piece is None:
        raise ValueError(f"{path}: no UnstructuredGrid/Piece element")
    n = int(piece.get("NumberOfPoints", "0"))
    points = piece.find("Points/DataArray")
    if points is None:
        raise ValueError(f"{path}: no Points/DataArray element")
    pos = _read_array(points, n)
    fields = {e.get("Name", ""): _read_array(e, n) for e in piece.findall("PointData/DataArray")}
    return pos, fields


def _read_array(elem: ET.Element, n: int) -> np.ndarray:
    """Decode one binary <DataArray> and reshape it to (n,) or (n, NumberOfComponents)."""
    name = elem.get("Name", "")
    if elem.get("format") != "binary":
        raise ValueError(f"DataArray {name!r}: only format='binary' is supported")
    vtk_type = elem.get("type", "")
    if vtk_type not in _VTK_TO_NUMPY:
        raise ValueError(f"DataArray {name!r}: unsupported type {vtk_type!r}")
    flat = _decode_binary(elem.text or "", vtk_type, name)
    ncomp = int(elem.get("NumberOfComponents", "1"))
    if flat.size != n * ncomp:
        raise ValueError(f"DataArray {name!r}: {flat.size} values, expected {n * ncomp}")
    return flat if ncomp == 1 else flat.reshape(n, ncomp)
