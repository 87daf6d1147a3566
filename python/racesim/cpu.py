"""The CPU a benchmark or a training estimate ran on, in the words that decide its numbers, and
how to read a benchmark run on a shared machine.

The simulator's LiDAR and camera use AVX2 where the CPU has it; the Dreamer learner's bf16
autocast needs AVX512-BF16 or AMX (`--precision auto` resolves to fp32 without them): the
learner that ran lidar 2.36x the older one on a CPU with AMX ran it 1.65x on one without
(docs/learner_performance.md). Every benchmark and training estimate names the CPU with
these flags.
"""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass
from pathlib import Path

HOW_TO_READ = (
    "how to read: the machine's load moves these numbers 2-3x from one minute to the next (the "
    "spread over rounds shows how much it did here); compare two builds or options side by side "
    "in one run on one machine and quote their ratio, not an absolute rate from another day"
)
"""The line every benchmark prints under its CPU line (and writes into its JSON)."""

FLAGS = ("avx2", "avx512f", "avx512_bf16", "amx")
"""The flags reported: `amx` stands for /proc/cpuinfo's amx_tile / amx_bf16 / amx_int8."""


@dataclass(frozen=True)
class CpuInfo:
    """What /proc/cpuinfo (or the platform module elsewhere) says about this CPU."""

    model_name: str
    vendor: str
    family: str
    model: str
    cores: int
    flags: dict[str, bool]

    def describe(self) -> str:
        """One line, e.g. `AMD EPYC (AuthenticAMD family 25 model 1), 2 cores; avx2 yes,
        avx512f no, avx512_bf16 no, amx no`."""
        ident = " ".join(
            part
            for part in (
                self.vendor,
                f"family {self.family}" if self.family else "",
                f"model {self.model}" if self.model else "",
            )
            if part
        )
        flags = ", ".join(f"{name} {'yes' if has else 'no'}" for name, has in self.flags.items())
        ident = f" ({ident})" if ident else ""
        return f"{self.model_name}{ident}, {self.cores} cores; {flags or 'flags unknown'}"

    def as_dict(self) -> dict:
        """The fields as a JSON-ready dict (benchmarks' --json output)."""
        return {
            "model_name": self.model_name,
            "vendor": self.vendor,
            "family": self.family,
            "model": self.model,
            "cores": self.cores,
            "flags": dict(self.flags),
        }


def parse_cpuinfo(text: str, cores: int) -> CpuInfo:
    """A CpuInfo from the text of /proc/cpuinfo (its first processor block)."""
    fields: dict[str, str] = {}
    for line in text.splitlines():
        if not line.strip():
            if fields:
                break  # the first processor's block is enough: they are identical
            continue
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    present = set(fields.get("flags", fields.get("Features", "")).split())
    flags = {name: name in present for name in FLAGS[:-1]}
    flags["amx"] = bool(present & {"amx_tile", "amx_bf16", "amx_int8"})
    return CpuInfo(
        model_name=fields.get("model name", "") or f"{platform.machine() or 'unknown'} CPU",
        vendor=fields.get("vendor_id", ""),
        family=fields.get("cpu family", ""),
        model=fields.get("model", ""),
        cores=cores,
        flags=flags if present else {},
    )


def cpu_info() -> CpuInfo:
    """This machine's CPU (Linux: /proc/cpuinfo; elsewhere only the model name)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        text = ""
    return parse_cpuinfo(text, cores or 1)


def load_average() -> tuple[float, float, float] | None:
    """The 1, 5 and 15 minute load averages (None where the OS has none)."""
    try:
        return os.getloadavg()
    except (AttributeError, OSError):
        return None


def machine_lines() -> list[str]:
    """The `cpu:` and `load:` lines a benchmark prints before its numbers."""
    info, load = cpu_info(), load_average()
    lines = [f"cpu: {info.describe()}"]
    if load is not None:
        lines.append(
            f"load: {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1 / 5 / 15 min) on "
            f"{info.cores} cores"
        )
    return lines


def machine_json() -> dict:
    """The same for a benchmark's JSON output."""
    load = load_average()
    return {
        "cpu": cpu_info().as_dict(),
        "load_average": list(load) if load is not None else None,
        "how_to_read": HOW_TO_READ,
    }
