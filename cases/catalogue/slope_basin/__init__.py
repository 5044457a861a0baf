"""The slope-basin case: its definition, criteria, self-references and report section."""
