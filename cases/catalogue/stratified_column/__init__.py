"""The stratified-column case: its definition, criteria, self-references and report section."""
