"""One module per paper-figure analogue; each returns HTML fragments with inline SVG."""
