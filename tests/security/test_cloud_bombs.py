"""Cloud files whose headers promise more than they hold, or far more than a cloud may be, are refused
from their headers with one line, before any large allocation. Each file is read by a real child
process under an address-space limit; its peak memory comes from the kernel (wait4)."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

ADDRESS_SPACE_BYTES = 3 << 30   # a bomb that slips through fails fast instead of taking the machine
PEAK_RSS_BYTES = 256 << 20      # a refused bomb costs about an interpreter with numpy
# The child reports its own peak (VmHWM of the exec'd image: ru_maxrss would count the forked copy
# of the test process too).
READ = ("import sys\nfrom pathlib import Path\nfrom zgrasp.services.planner.io import CloudError, load_cloud\n"
        "def peak():\n    print(next(l for l in open('/proc/self/status') if l.startswith('VmHWM')), end='')\n"
        "try:\n    load_cloud(Path(sys.argv[1]))\nexcept CloudError as e:\n    print(e)\n    peak()\n    sys.exit(2)\n"
        "peak()\n")
XYZ = "property float x\nproperty float y\nproperty float z\n"


def read_in_child(path: Path) -> tuple[int, str, int]:
    """(exit code, output, peak RSS bytes) of a child process loading ``path`` like ``grasp plan`` does."""
    limit = lambda: resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE_BYTES, ADDRESS_SPACE_BYTES))  # noqa: E731
    child = subprocess.Popen([sys.executable, "-c", READ, str(path)], preexec_fn=limit, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, cwd=Path(__file__).resolve().parents[2])
    output = child.stdout.read()
    _, status, _ = os.wait4(child.pid, 0)
    child.returncode = os.waitstatus_to_exitcode(status)
    lines = output.splitlines()
    peak_kib = int(lines[-1].split()[1]) if lines and lines[-1].startswith("VmHWM") else 1 << 40
    return child.returncode, "\n".join(lines[:-1]), peak_kib * 1024


def npy_header(shape: tuple[int, ...]) -> bytes:
    import io
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f4", "fortran_order": False, "shape": shape})
    return buf.getvalue()  # magic string included


def ply_ascii_bomb(path: Path) -> None:
    path.write_text(f"ply\nformat ascii 1.0\nelement vertex 1000000000\n{XYZ}end_header\n0 0 1\n")


def ply_binary_short(path: Path) -> None:
    path.write_bytes(f"ply\nformat binary_little_endian 1.0\nelement vertex 100000\n{XYZ}end_header\n".encode()
                     + np.ones((10, 3), np.float32).tobytes())


def pcd_bomb(path: Path) -> None:
    path.write_text("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1000000000\nHEIGHT 1\n"
                    "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1000000000\nDATA ascii\n0 0 1\n")


def npz_header_bomb(path: Path) -> None:
    """A member whose .npy header declares 10^9 points over a few bytes of data."""
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("points.npy", npy_header((1_000_000_000, 3)) + b"\0" * 12)


def npz_deflate_bomb(path: Path) -> None:
    """256 MiB of zeros that deflate to a few hundred kB (written in chunks: no big buffer here)."""
    chunk, chunks = bytes(8 << 20), 32
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf, zf.open("points.npy", "w", force_zip64=True) as f:
        f.write(npy_header((len(chunk) * chunks // 12, 3)))
        for _ in range(chunks):
            f.write(chunk)


@pytest.mark.parametrize("make, name, says", [
    (ply_ascii_bomb, "bomb.ply", "declares 1000000000 points, over the cap"),
    (ply_binary_short, "short.ply", "holds at most"),
    (pcd_bomb, "bomb.pcd", "declares 1000000000 points, over the cap"),
    (npz_header_bomb, "header.npz", "declares 12000000000 bytes"),
    (npz_deflate_bomb, "deflate.npz", "over the cap"),
])
def test_a_cloud_bomb_is_refused_from_its_header(tmp_path, make, name, says):
    path = tmp_path / name
    make(path)
    code, output, peak = read_in_child(path)
    assert code == 2 and says in output and len(output.strip().splitlines()) == 1, output[-500:]
    assert peak < PEAK_RSS_BYTES, f"peak RSS {peak >> 20} MiB reading a refused {path.stat().st_size}-byte file"
