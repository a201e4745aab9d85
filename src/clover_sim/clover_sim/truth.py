"""Ground truth of each simulated jump: true event times, MCU stamps, the model's figures."""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

from clover_msgs_py.contract.report import JumpReport

# extra DiagnosticStatus keys of sim/truth, beyond the JumpReport's own (docs/sim.md)
EXTRA_KEYS = ('mcu_release_us', 'mcu_takeoff_us', 'mcu_landing_us', 'boot_id', 'theta_release',
              'E_K_robot', 'E_P_robot', 'mass_robot')


@dataclass(frozen=True)
class JumpTruth:
    """One jump as it really happened: times in s of the true simulation clock, energies in J."""
    index: int
    boot_id: int
    t_release: float
    t_takeoff: float
    t_landing: float
    mcu_release_us: int      # the same instants as the IMU frames would stamp them (offset, drift, wrap)
    mcu_takeoff_us: int
    mcu_landing_us: int
    theta_release: float     # rad
    flight_time: float       # s
    v0: float                # m/s
    apex: float              # m
    E_K: float               # J, per dyad as in the paper (and every JumpReport)
    E_P: float               # J, per dyad (one band)
    efficiency: float        # E_K / E_P
    E_K_robot: float         # J, whole robot
    E_P_robot: float         # J, whole robot (all bands)
    mass_robot: float        # kg, whole robot

    def report(self) -> JumpReport:
        """The contract's JumpReport carrying the true values (E_K, E_P per dyad, as the contract says)."""
        return JumpReport(t_release=self.t_release, t_takeoff=self.t_takeoff,
                          t_landing=self.t_landing, flight_time=self.flight_time, v0=self.v0,
                          apex=self.apex, E_K=self.E_K, E_P=self.E_P, efficiency=self.efficiency,
                          flags=(), confidence=1.0, index=self.index)

    def key_values(self) -> list[tuple[str, str]]:
        """JumpReport key-values plus EXTRA_KEYS, as strings for a DiagnosticStatus."""
        return self.report().to_key_values() + [(k, repr(getattr(self, k))) for k in EXTRA_KEYS]

    def to_dict(self) -> dict:
        """JSON-ready dict of every field."""
        return asdict(self)


def write_json(path: str | Path, jumps, injected: dict, extra: dict | None = None) -> None:
    """Atomically write the truth file: {'jumps': [...], 'injected': {...}, ...}."""
    path = Path(path)
    doc = {'jumps': [j.to_dict() for j in jumps], 'injected': injected}
    doc.update(extra or {})
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(json.dumps(doc, indent=1))
    os.replace(tmp, path)
