"""A measured trial (issue 19): five scenario sections as a pydantic v2 schema, against
fleetsim's hand-written checks (fleetsim/scenario.py). Not part of the package; run with
a Python that has pydantic (`pip install pydantic`):

    python benchmarks/schema_trial/pydantic_sections.py

It prints, for each bad input, today's message and the message this schema gives through
one formatter, so the two can be compared line by line.
"""

from __future__ import annotations

import difflib
import sys
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

MAX_CANISTER_G = 10_000.0
Strict = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)
Num = Annotated[float, Field(strict=False)]


class Fuel(BaseModel):
    model_config = Strict
    rvp_psi: Annotated[Num, Field(ge=4.0, le=16.0)]
    ethanol_pct: Annotated[Num, Field(ge=0.0, le=100.0)] = 0.0


class Canister(BaseModel):
    model_config = Strict
    backpurge_fraction: Annotated[Num, Field(ge=0.0, le=1.0)] = 0.238
    initial_load_g: Annotated[Num, Field(ge=0.0, le=MAX_CANISTER_G)] = 0.0
    backpurge_rule: Literal["nightly", "drop"] = "nightly"
    backpurge_reference_drop_f: Annotated[Num, Field(gt=0.0, le=180.0)] | None = None

    @model_validator(mode="after")
    def _reference(self):
        if self.backpurge_rule == "drop" and self.backpurge_reference_drop_f is None:
            raise ValueError("backpurge_reference_drop_f: required with backpurge_rule = 'drop'")
        if self.backpurge_rule != "drop" and self.backpurge_reference_drop_f is not None:
            raise ValueError("backpurge_reference_drop_f: only used with backpurge_rule = 'drop'")
        return self


class Aggregate(BaseModel):
    model_config = Strict
    published_curve: str | None = None
    published_capacity_g: Annotated[Num, Field(gt=0.0)] | None = None
    convention: Literal["fleetsim", "moves"] = "fleetsim"


class Output(BaseModel):
    model_config = Strict
    hourly_vehicles: bool = False
    trace_vehicles: Annotated[int, Field(ge=0, le=100_000)] = 200
    chunk_size: Annotated[int, Field(ge=1)] = 250_000


class Analysis(BaseModel):
    model_config = Strict
    curve_max_tvg_g: Annotated[Num, Field(ge=1.0, le=100 * MAX_CANISTER_G)] | None = None
    curve_points: Annotated[int, Field(ge=10, le=100_000)] = 201
    fit_curve: Literal["weighted", "normalized"] = "weighted"
    bootstrap: Annotated[int, Field(ge=0, le=10_000)] = 0


class Sections(BaseModel):
    model_config = ConfigDict(extra="ignore")
    fuel: Fuel
    canister: Canister = Canister()
    aggregate: Aggregate = Aggregate()
    output: Output = Output()
    analysis: Analysis = Analysis()


def one_line(exc: ValidationError, model=Sections) -> str:
    """pydantic's first error in fleetsim's form: ``key.path: what is allowed, got X``."""
    e = exc.errors()[0]
    key = ".".join(str(p) for p in e["loc"])
    if e["type"] == "extra_forbidden":
        section = model.model_fields[e["loc"][0]].annotation
        known = sorted(section.model_fields)
        hint = difflib.get_close_matches(str(e["loc"][-1]), known, n=1)
        tip = f" (did you mean {hint[0]!r}?)" if hint else ""
        return f"{key}: unknown key{tip}; allowed here: {', '.join(known)}"
    return f"{key}: {e['msg']}, got {e.get('input')!r}"


CASES = [
    {"fuel": {"rvp_psi": 20.0}},
    {"fuel": {"rvp_psi": "9"}},
    {"fuel": {"rvp_psi": float("nan")}},
    {"fuel": {"rvp_psi": True}},
    {"fuel": {}},
    {"fuel": {"rvp_psi": 9.0, "ethanol_pc": 10.0}},
    {"fuel": {"rvp_psi": 9.0}, "canister": {"backpurge_rule": "drop"}},
    {"fuel": {"rvp_psi": 9.0}, "output": {"chunk_size": 0}},
    {"fuel": {"rvp_psi": 9.0}, "analysis": {"fit_curve": "both"}},
    {"fuel": {"rvp_psi": 9.0}, "output": {"trace_vehicles": 2.5}},
]


def today(case: dict) -> str:
    import tomllib  # noqa: F401 - the scenario module reads TOML; here the data is given

    from fleetsim.errors import FleetsimInputError
    from fleetsim.scenario import scenario_from_data

    data = {"scenario": {"name": "t"}, "environment": {"diurnal": {"min_f": 65.0,
                                                                 "max_f": 105.0}},
            "groups": [{"name": "g", "vehicles": 1, "headspace_gal": 10.0,
                        "canister_g": 80.0}], **case}
    try:
        scenario_from_data(data, "")
    except FleetsimInputError as exc:
        return str(exc)
    return "(accepted)"


if __name__ == "__main__":
    for case in CASES:
        try:
            Sections.model_validate(case)
            mine = "(accepted)"
        except ValidationError as exc:
            mine = one_line(exc)
        print(f"case     {case}\ntoday    {today(case)}\npydantic {mine}\n")
