"""Built-in catalogue cases."""
