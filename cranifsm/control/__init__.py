"""Milling force controllers: the PID baseline and the paper's hybrid admittance controller."""
