"""Machine details for the benchmark reports (shared by the benchmark scripts)."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def machine() -> dict:
    """CPU model, cores, RAM, OS and the versions of Python, numpy and OpenCV."""
    import cv2
    import numpy as np

    model = "unknown CPU"
    ram = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
        mem = next(line for line in Path("/proc/meminfo").read_text().splitlines()
                   if line.startswith("MemTotal"))
        ram = f"{int(mem.split()[1]) / 1024 ** 2:.1f} GiB"
    except (OSError, StopIteration):
        pass
    return {"cpu": model, "cores": os.cpu_count(), "ram": ram,
            "python": platform.python_version(), "numpy": np.__version__,
            "opencv": cv2.__version__, "os": f"{platform.system()} {platform.release()}"}


def machine_line(info: dict) -> str:
    """``Machine: CPU, N cores, RAM RAM, OS; Python x, numpy y, OpenCV z`` (no full stop),
    the start of every results file's machine paragraph."""
    return (f"Machine: {info['cpu']}, {info['cores']} cores, {info['ram']} RAM, {info['os']}; "
            f"Python {info['python']}, numpy {info['numpy']}, OpenCV {info['opencv']}")


_REPO = Path(__file__).resolve().parent.parent


def shown_command(script: str, argv) -> str:
    """The command line as a results file shows it: ``.venv/bin/python SCRIPT ARGS``,
    with absolute paths made relative to the repository (or ``<path>``): a path
    of this machine says nothing on another one."""
    def shown(arg: str) -> str:
        if not os.path.isabs(arg):
            return arg
        try:
            return str(Path(arg).resolve().relative_to(_REPO))
        except ValueError:
            return "<path>"

    return f".venv/bin/python {script}" + "".join(f" {shown(a)}" for a in argv)


def write_results(out: Path, text: str) -> None:
    """Write a results file and say where, relative to the repository if inside it."""
    out.write_text(text)
    try:
        where = out.resolve().relative_to(_REPO)
    except ValueError:
        where = out
    print(f"wrote {where}")
