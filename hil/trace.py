"""What a run records: per plant step, every signal of the plant and the ECU's outputs."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plant.scenario import Scenario

__all__ = ["Trace"]


@dataclass
class Trace:
    """Per-plant-step record of one run (arrays of equal length)."""

    scenario: Scenario
    gear: int
    series: dict[str, np.ndarray] = field(default_factory=dict)
    plant_backend: str = ""  # which plant made it (plant.compiled.backend_name), if known
    ecu_core: str = ""  # which ECU core ran (ecu.cores: python or c; "" without control)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.series[key]
