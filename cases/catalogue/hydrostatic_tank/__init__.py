"""The hydrostatic-tank case: its definition, criteria, self-references and report section."""
