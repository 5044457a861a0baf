"""The taylor-green case: its definition, criteria, self-references and report section."""
