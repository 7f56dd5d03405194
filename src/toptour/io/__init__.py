"""Files: TOML problem files, the SQLite result store, figures (Fig. 3-7)."""
