"""The tajnesaei-dry case: its definition, criteria, self-references and report section."""
