"""The viroulet-subaerial case: its definition, criteria, self-references and report section."""
