"""The release's version keys, which every JSON summary and every recording carries.

Semantic versioning with DESIGN.md's contracts (the command line, the JSON summary, the scenario
files, the fault codes, ``cranifsm emulate``) as the public API, and the README's extensions with them:
a change that breaks a tool scripting against them bumps the major version; a compatible extension (a
new key, option, fault code or subcommand) the minor; a fix the patch. ``CONTRACT_VERSION`` versions
the contracts alone (``MAJOR.MINOR``, the same rules), so a tool can check what it reads without a
table of package versions: a reader written for contract 1.0 reads any 1.x.
"""

from __future__ import annotations

from cranifsm import __version__

CONTRACT_VERSION = "1.0"
"""The version of the contracts this release implements (DESIGN.md plus the README's extensions)."""

VERSION_KEY = "cranifsm_version"
CONTRACT_VERSION_KEY = "contract_version"


def version_keys() -> dict[str, str]:
    """The package's and the contract's version, as the summary's extension keys."""
    return {VERSION_KEY: __version__, CONTRACT_VERSION_KEY: CONTRACT_VERSION}
