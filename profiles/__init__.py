"""The shipped profiles, as package data: the build maps this folder onto the package
``cranifsm._profiles`` (see ``setup.py``; ``cranifsm.shipped`` reads them through
``importlib.resources``). This file only makes the folder a package for the editable install's import
hook; the profiles themselves are the ``*.toml`` files here and in ``hardware/``."""
