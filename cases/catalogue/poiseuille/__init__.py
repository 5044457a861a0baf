"""The poiseuille case: its definition, criteria, self-references and report section."""
