"""The text helpers the report's sections share: the number formats of its tables (a value to fixed digits or
a dash, a percentage, a pair of peaks, a value ± its standard deviation) and a reproduction run's metrics found in
the summary by its case, controller and plant.
"""

from __future__ import annotations

__all__: list[str] = []


def _f(v, d=2):
    return "—" if v is None else f"{v:.{d}f}"


def _peaks(p, d=2):
    return f"[{_f(p[0], d)}, {_f(p[1], d)}]"


def _pct(v):
    return "—" if v is None else f"{v:.1f} %"


def _pm(v, sd, d=4):
    return f"{v:.{d}g} ± {sd:.2g}"


def _find(s, case, controller, plant, kffa=0.012, itot=0.012):
    for row in s["reproduction"].values():
        sp = row["spec"]
        if (sp["case"], sp["controller"], sp["plant"]) != (case, controller, plant):
            continue
        if controller != "pid" and (sp["kffa"] is None) != (kffa is None):
            continue
        if controller != "pid" and kffa is not None and abs(sp["kffa"] - kffa) > 1e-6:
            continue
        if plant == "simplified" and abs(sp["plant_itot"] - itot) > 1e-6:
            continue
        return row["metrics"]
    return None
