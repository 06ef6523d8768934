"""``grasp doctor`` tells the truth about rendering."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from zgrasp.services.sim import doctor

REPO = Path(__file__).resolve().parents[2]


def test_doctor_names_the_device_and_renders(capsys):
    rc = doctor.main([])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "SAPIEN renders on:" in out and "descriptorBindingPartiallyBound: yes" in out and "ICD in use:" in out
    assert "(expected 0.900)" in out


def test_doctor_explains_a_missing_driver(tmp_path):
    env = dict(os.environ, VK_ICD_FILENAMES=str(tmp_path / "no_such_icd.json"), VK_DRIVER_FILES=str(tmp_path / "none.json"),
               PYTHONPATH=str(REPO))
    r = subprocess.run([sys.executable, "-m", "zgrasp.services.sim.doctor"], cwd=REPO, env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 1
    assert "fix: run `make setup`" in r.stdout
