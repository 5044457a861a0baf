"""The heinrich-wedge case: its definition, criteria, self-references and report section."""
