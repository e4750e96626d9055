"""Reads the particle frames ipsph writes (VTK XML UnstructuredGrid, inline base64 binary with
UInt32 headers, see app/vtu.cpp) into numpy arrays. Used by the plotting scripts."""
import base64
import re
import xml.etree.ElementTree as ET

import numpy as np

_TYPES = {"Float64": np.float64, "Float32": np.float32, "Int32": np.int32, "Int64": np.int64,
          "UInt8": np.uint8, "UInt32": np.uint32}


def _decode(element):
    raw = base64.b64decode("".join(element.text.split()))
    count = np.frombuffer(raw[:4], dtype=np.uint32)[0]
    data = np.frombuffer(raw[4:4 + count], dtype=_TYPES[element.get("type")])
    components = int(element.get("NumberOfComponents", "1"))
    return data.reshape(-1, components) if components > 1 else data


def read_frame(path):
    """Returns a dict: points (N x 3), and every PointData array by name, plus 'time'."""
    root = ET.parse(path).getroot()
    piece = root.find("./UnstructuredGrid/Piece")
    out = {"points": _decode(piece.find("./Points/DataArray"))}
    for array in piece.findall("./PointData/DataArray"):
        out[array.get("Name")] = _decode(array)
    time = root.find(".//FieldData/DataArray[@Name='TimeValue']")
    if time is not None:
        out["time"] = float(time.text.split()[0]) if time.get("format") == "ascii" else float(_decode(time)[0])
    return out


def frame_series(run_dir):
    """(time, path) of every frame listed in run_dir/particles.pvd."""
    root = ET.parse(f"{run_dir}/particles.pvd").getroot()
    return [(float(d.get("timestep")), f"{run_dir}/{d.get('file')}") for d in root.iter("DataSet")]
