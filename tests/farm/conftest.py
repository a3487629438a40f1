"""Fixtures for the farm tests: the built add-on and a one-node Slurm cluster (slurm_local.sh)."""

import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BUILD = os.environ.get("LUCENT_BUILD", os.path.join(REPO, "build"))
ADDON = os.path.join(BUILD, "addon", "lucent")
SLURM_SCRIPT = os.path.join(REPO, "tests", "farm", "slurm_local.sh")


@pytest.fixture(scope="session")
def farm_module():
    """addon/farm.py as `make build` copies it (plain Python: imported without Blender)."""
    if not os.path.isfile(os.path.join(ADDON, "farm.py")):
        pytest.fail(f"{ADDON}/farm.py is missing: run make build")
    sys.path.insert(0, ADDON)
    import farm

    return farm


@pytest.fixture(scope="session")
def slurm(tmp_path_factory):
    """Starts a private Slurm (munged, slurmctld, slurmd) for the session; yields its SLURM_CONF.

    Its folder is unique to this run, so a second run, or a cluster someone else started, is left
    alone. The daemons are stopped at the end, whatever the tests did.
    """
    folder = str(tmp_path_factory.mktemp("slurm"))
    p = subprocess.run([SLURM_SCRIPT, "start", folder], capture_output=True, text=True, timeout=120)
    if p.returncode != 0:
        subprocess.run([SLURM_SCRIPT, "stop", folder], capture_output=True, timeout=120)
        pytest.fail(f"could not start the local Slurm ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    conf = os.path.join(folder, "slurm.conf")
    saved = os.environ.get("SLURM_CONF")
    os.environ["SLURM_CONF"] = conf
    try:
        yield conf
    finally:
        subprocess.run([SLURM_SCRIPT, "stop", folder], capture_output=True, timeout=120)
        if saved is None:
            os.environ.pop("SLURM_CONF", None)
        else:
            os.environ["SLURM_CONF"] = saved
