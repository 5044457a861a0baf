"""The standing-wave case: its definition, criteria, self-references and report section."""
