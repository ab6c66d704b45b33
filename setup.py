"""Build configuration that pyproject.toml cannot express: the shipped profiles as package data.

The repository keeps the profiles in one place, the top-level ``profiles/`` folder (DESIGN.md section
1). The build maps that folder onto the package ``cranifsm._profiles`` (``package_dir``), so the wheel
carries them inside ``cranifsm`` and an editable install finds them in ``profiles/`` itself; either way
``cranifsm.shipped`` reads them through ``importlib.resources``, never relative to a source tree.
``pyproject.toml`` can list packages either found or named, not both: the found ones are named here.
"""

from setuptools import find_packages, setup

SHIPPED_PROFILES = "cranifsm._profiles"
SHIPPED_HARDWARE = f"{SHIPPED_PROFILES}.hardware"
SHIPPED_EXAMPLES = f"{SHIPPED_HARDWARE}.examples"

setup(
    packages=[
        *find_packages(include=["cranifsm*", "drivers*", "safety*"]),
        SHIPPED_PROFILES,
        SHIPPED_HARDWARE,
        SHIPPED_EXAMPLES,
    ],
    package_dir={SHIPPED_PROFILES: "profiles"},
    package_data={SHIPPED_PROFILES: ["*.toml"], SHIPPED_HARDWARE: ["*.toml"], SHIPPED_EXAMPLES: ["*.toml"]},
)
