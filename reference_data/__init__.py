"""Digitised reference data (see PROVENANCE.md), shipped as package data and read through
``importlib.resources`` (``cases.references.reference_root``)."""
