"""The best point of a sweep as a study file (with its scaled plant robot file), and the small TOML writer
it uses."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from armgen.derive.errors import InputError
from armgen.derive.files import read_toml
from armgen.derive.mechanics.robot import robot_reference
from armgen.derive.study import SAFEGUARDS, load_study, merge_changes

from armgen.runtime.sweep.axes import plant_blocks
from armgen.runtime.sweep.file import Sweep
from armgen.runtime.sweep.params import design_of, sensing_changes


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"cannot write {v} to TOML")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)


def to_toml(data: dict, header: str = "") -> str:
    """A small TOML writer for study and robot files: top-level keys, then one ``[table]`` per dict
    and ``[[table]]`` per list of dicts (nested values inline)."""
    lines = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    arrays = {k: v for k, v in data.items() if isinstance(v, list) and v and all(isinstance(x, dict) for x in v)}
    for k, v in data.items():
        if k not in tables and k not in arrays:
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in tables.items():
        lines += ["", f"[{_toml_key(k)}]"] + [f"{_toml_key(a)} = {_toml_value(b)}" for a, b in v.items()]
    for k, v in arrays.items():
        for item in v:
            lines += ["", f"[[{_toml_key(k)}]]"] + [f"{_toml_key(a)} = {_toml_value(b)}" for a, b in item.items()]
    return "\n".join(lines) + "\n"


def _scaled_plant(sw: Sweep, values: dict) -> dict | None:
    """The plant robot file's data with the point's plant axes applied (None when the point leaves it alone)."""
    keys = [k for k in values if k.startswith("plant.") or k == "smoothing"]
    if not keys:
        return None
    if sw.study.plant.is_urdf:
        raise InputError(f"the plant {sw.study.plant.name} is a URDF robot: the point's plant factors "
                         f"({', '.join(keys)}) scale its lumped bodies' parameters, which no robot file states; "
                         "apply them to p (plant.link<i>.<field>)", file=sw.study.plant.source)
    data = read_toml(Path(sw.study.plant.source))
    links = data["links"]
    for k in keys:
        if k == "smoothing":
            for ln in links:
                ln.setdefault("friction", {})["smoothing"] = float(values[k])
            continue
        for b in plant_blocks(k, sw.study.n):
            _, lk, fld = b.split(".")
            ln = links[int(lk[4:]) - 1]
            if fld == "mass":
                ln["mass"] = float(ln["mass"]) * values[k]
            elif fld == "a":
                ln["dh"]["a"] = float(ln["dh"]["a"]) * values[k]
            else:
                ln.setdefault("friction", {})[fld] = float(ln.get("friction", {}).get(fld, 0.0)) * values[k]
    data["name"] = f"{data['name']}_sweep"
    return data


def best_study_texts(sw: Sweep, best: dict, path: Path) -> dict[str, str]:
    """The best point as a study file to be written at ``path`` (robot references as absolute paths) and, when the
    point scales the plant, its plant robot file beside it (``<stem>_plant.toml``): {file name: text}, checked to
    load (written into a private temporary folder first; :class:`InputError` otherwise)."""
    import tempfile
    texts = _texts(sw, best, Path(path).resolve())
    with tempfile.TemporaryDirectory(prefix="armgen-best-") as tmp:
        trial = _texts(sw, best, Path(tmp) / Path(path).name)
        for name, text in trial.items():
            (Path(tmp) / name).write_text(text, encoding="utf-8")
        load_study(Path(tmp) / Path(path).name)   # it must load
    return texts


def write_best_study(sw: Sweep, best: dict, path: Path) -> Path:
    """Write :func:`best_study_texts` at ``path`` (each file atomically) and return the study file's path."""
    from armgen.runtime.results import write_text
    path = Path(path).resolve()
    for name, text in best_study_texts(sw, best, path).items():
        write_text(path.with_name(name), text)
    return path


def _texts(sw: Sweep, best: dict, path: Path) -> dict[str, str]:
    src = Path(sw.study.source)
    data = read_toml(src)
    values = {k: best[k] for k in sw.columns}
    d = design_of(sw.study, values)
    out: dict[str, str] = {}
    changes = {"name": f"{sw.study.name}_sweep_best",
               "description": (f"{sw.study.name} with the best point of sweep {sw.source} "
                               f"(point {best['point']}, objective {best['objective']:.4g})"),
               "plant": robot_reference(sw.study.plant), "model": robot_reference(sw.study.model)}
    plant = _scaled_plant(sw, values)
    if plant is not None:
        ppath = path.with_name(path.stem + "_plant.toml")
        out[ppath.name] = to_toml(plant, f"plant of {path.name}: {sw.study.plant.source} with the sweep's factors")
        changes["plant"] = str(ppath)
    L = d["L"]
    design = {"Q": [float(x) for x in np.diag(d["Q"])], "R": [float(x) for x in np.diag(d["R"])],
              "epsilon": d["epsilon"], "epsilon_tanh": d["epsilon_tanh"], "lambda": d["lam"],
              "L": float(L[0]) if np.all(L == L[0]) else [float(x) for x in L],
              **{k: float(d[k]) for k in SAFEGUARDS if d[k] is not None}}
    if "theta0" in values:
        design["theta0"] = float(values["theta0"])
    changes.update(gains={"Kp": [float(x) for x in d["Kp"]], "Kv": [float(x) for x in d["Kv"]]}, design=design)
    if "sample_time" in values:
        changes["sampling.sample_time"] = float(values["sample_time"])
    sensing = sensing_changes(values)
    for k, v in sensing.items():
        if v is not None:   # None: exact q, the study's encoder dropped below
            changes[f"sampling.{k}"] = int(v) if k == "encoder_counts" else v
    if "disturbance" in values and "disturbance" in data:
        changes["disturbance.joints"] = [[{**t, "amplitude": float(t["amplitude"]) * values["disturbance"]}
                                          for t in terms] for terms in data["disturbance"]["joints"]]
    data = merge_changes(data, changes).data  # the one rule of a change to a study: tables merge key by key
    for k in SAFEGUARDS:
        if d[k] is None:  # off at this point (an axis value inf): the file's own value goes
            data["design"].pop(k, None)
    if "encoder_counts" in sensing and sensing["encoder_counts"] is None:   # exact q at this point: no encoder
        data.get("sampling", {}).pop("encoder_counts", None)
    head = (f"Written by armgen sweep {sw.source}: the best point meeting the constraints.\n"
            f"Axis values: {json.dumps(values)}\n"
            f"The sweep ran a horizon of {sw.horizon:g} s (window {sw.window[0]:g}-{sw.window[1]:g} s); "
            "[simulation] below is the study's own.")
    out[path.name] = to_toml(data, head)
    return out
