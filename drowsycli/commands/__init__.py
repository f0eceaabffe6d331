"""One module per command (or per small family of commands): parse, one call into ``pipelines``, render."""
