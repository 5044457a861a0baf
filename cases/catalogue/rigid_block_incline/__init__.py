"""The rigid-block-incline case: its definition, criteria, self-references and report section."""
