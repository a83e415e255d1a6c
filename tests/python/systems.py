"""The co-simulation systems of the repository, read from `systems/*.ssd` (docs/design.md §11).

Every environment ships one SSD that names its two FMUs (`source="../target/fmu/<id>.fmu"`), the
connections between them, the controller's scenario (inline ParameterBindings) and the default
experiment. The cross-tool tests take the list of environments and FMUs from here, so a new
environment is covered by adding its SSD, with no second list of names in the tests.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
SYSTEMS_DIR = REPO_ROOT / "systems"

_NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "orc": "urn:neural-fmu:orchestrator",
}
_VALUE_TYPES = ("Real", "Integer", "Boolean", "String")


@dataclass(frozen=True)
class Component:
    """One FMU instance of a system."""

    name: str
    fmu: Path
    bindings: dict = field(default_factory=dict)  # variable -> value (float, int, bool or str)

    @property
    def model_identifier(self) -> str:
        """The FMU's file stem, which `cargo xtask fmu` makes its model identifier."""
        return self.fmu.stem


@dataclass(frozen=True)
class System:
    """One `systems/<name>.ssd`: components in SSD order and output -> input connections."""

    name: str
    ssd: Path
    components: tuple
    connections: tuple  # (start element, start connector, end element, end connector)
    stop_time: float
    step: float

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(f"{self.ssd.name} has no component {name!r}")


def _binding_value(parameter: ET.Element):
    for kind in _VALUE_TYPES:
        node = parameter.find(f"ssv:{kind}", _NS)
        if node is None:
            continue
        text = node.get("value")
        if kind == "Real":
            return float(text)
        if kind == "Integer":
            return int(text)
        if kind == "Boolean":
            return text.strip().lower() in ("true", "1")
        return text
    raise ValueError(f"parameter {parameter.get('name')!r} has no value of a known type")


def read_system(ssd: Path) -> System:
    """Parse one SSD (sources resolved relative to the SSD's folder)."""
    root = ET.parse(ssd).getroot()
    system = root.find("ssd:System", _NS)
    components = []
    for el in system.find("ssd:Elements", _NS).findall("ssd:Component", _NS):
        bindings = {}
        for p in el.findall(".//ssd:ParameterBinding//ssv:Parameter", _NS):
            bindings[p.get("name")] = _binding_value(p)
        source = (ssd.parent / el.get("source")).resolve()
        components.append(Component(el.get("name"), source, bindings))
    connections = tuple(
        (c.get("startElement"), c.get("startConnector"), c.get("endElement"),
         c.get("endConnector"))
        for c in system.find("ssd:Connections", _NS).findall("ssd:Connection", _NS))
    experiment = root.find("ssd:DefaultExperiment", _NS)
    stop_time = float(experiment.get("stopTime")) if experiment is not None else 25.0
    step_node = root.find(".//orc:Experiment", _NS)
    step = float(step_node.get("stepSize")) if step_node is not None else 0.001
    return System(system.get("name"), ssd, tuple(components), connections, stop_time, step)


def discover() -> list[System]:
    """Every `systems/*.ssd`, sorted by file name."""
    return [read_system(p) for p in sorted(SYSTEMS_DIR.glob("*.ssd"))]


def all_components() -> list[Component]:
    """Every FMU of every system, each once (first occurrence), in system order."""
    seen, out = set(), []
    for s in discover():
        for c in s.components:
            if c.fmu not in seen:
                seen.add(c.fmu)
                out.append(c)
    return out
