"""The grilli-submerged case: its definition, criteria, self-references and report section."""
